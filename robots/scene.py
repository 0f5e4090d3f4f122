"""Arm + pen + table (+ paper) in one Drake MultibodyPlant.

:func:`build_scene` is used by the planners (continuous plant, no table) and by the simulation
(discrete plant with contact, and again without the table as the controller's plant).

Contact design (for the simulation):

* The only collision geometry that can touch anything is a small sphere at the pen tip (its
  lowest point is the tip) and the paper, a thin box on the table. Point contact, compliant:
  both carry the same :class:`ContactSettings` material (stiffness set so the pair's combined
  stiffness is ``point_stiffness``). Hydroelastic contact is not used.
* The arm keeps its collision primitives (useful for proximity queries), but collisions are
  filtered between every pair of arm and pen geometries and between the arm and the table or
  paper, and between the pen and the table. So the one unfiltered pair is pen tip vs paper.
  The simulation plant (``contact_geometry_only=True``) keeps no geometry but the tip's and the
  paper's collision shapes, so that its contact query, every step, has nothing else to pose (the
  recording draws its own scene).

Pen holder (the simulation plant only, ``holder=PenHolder()``): the pen's nib sits on a slider
(its own model instance ``pen_holder``) on a prismatic joint along the pen axis, pushed out
against its stop by a preloaded spring (Drake ``PrismaticSpring``) with joint damping, as a
spring-loaded pen holder does. Joint position = compression (m, towards the flange), 0 at the
stop, limited to ``travel_m``. At 0 the nib is exactly where the rigid pen's tip is, so the
planners' rigid tip frame is the holder's tip at rest; the controllers' models keep the rigid
pen (they do not know the holder).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
from pydrake.geometry import (
    AddContactMaterial,
    Box,
    CollisionFilterDeclaration,
    Cylinder,
    GeometryId,
    GeometrySet,
    ProximityProperties,
    SceneGraph,
    Sphere,
)
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (
    AddMultibodyPlantSceneGraph,
    ContactModel,
    CoulombFriction,
    MultibodyPlant,
)
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    Frame,
    ModelInstanceIndex,
    PrismaticJoint,
    PrismaticSpring,
    RigidBody,
    RotationalInertia,
    SpatialInertia,
)
from pydrake.systems.framework import DiagramBuilder

from robots.registry import RobotSpec

__all__ = ["ContactSettings", "PenHolder", "Scene", "build_scene", "PEN_TIP_FRAME", "PEN_BODY", "PEN_SLIDER"]

PEN_BODY = "pen"
PEN_TIP_FRAME = "pen_tip"
PEN_SLIDER = "pen_slider"

PEN_RGBA = (0.08, 0.12, 0.45, 1.0)
PEN_TIP_RGBA = (0.05, 0.05, 0.05, 1.0)
TABLE_RGBA = (0.62, 0.47, 0.32, 1.0)
PAPER_RGBA = (0.97, 0.97, 0.95, 1.0)


@dataclass(frozen=True)
class ContactSettings:
    """Compliant point contact between the pen tip and the paper.

    Attributes
    ----------
    point_stiffness : float
        Combined stiffness of the tip-paper pair (N/m).
    hunt_crossley_dissipation : float
        Hunt-Crossley dissipation (s/m).
    friction : tuple[float, float]
        Static and dynamic Coulomb friction of the pair.
    paper_margin_m : float
        Extra paper around the writing area on each side (m).
    """

    point_stiffness: float = 5.0e3
    hunt_crossley_dissipation: float = 20.0
    friction: tuple[float, float] = (0.3, 0.25)
    paper_margin_m: float = 0.02


@dataclass(frozen=True)
class PenHolder:
    """A spring-loaded pen holder: the nib on a preloaded spring along the pen axis.

    Figures of a light compliant pen/tool holder (assumed; spring-loaded plotter pen holders and
    drag-knife holders are sold with 0.2-1 N/mm springs): 300 N/m with 0.3 N preload, so
    1-3 mm of compression presses with 0.6-1.2 N, a light handwriting force.

    Attributes
    ----------
    stiffness_n_per_m : float
        Spring stiffness (N/m).
    preload_n : float
        Spring force at the stop (N): the nib does not move below this force.
    damping_n_s_per_m : float
        Viscous damping of the slider (N s/m).
    travel_m : float
        Compression at which the slider hits its back stop (m).
    slider_mass_kg : float
        Moving mass: nib and slider (kg), taken from the pen's mass.
    lift_force_n : float
        Pull of the pen-lift solenoid (N) along the joint (compressing the spring) while the pen
        is up; 0 for a holder without a pen lift (:mod:`robots.pen_lift`).
    lift_switch_s : float
        Time the solenoid's force takes to switch on or off (s).
    """

    stiffness_n_per_m: float = 300.0
    preload_n: float = 0.3
    damping_n_s_per_m: float = 0.5
    travel_m: float = 0.010
    slider_mass_kg: float = 0.008
    lift_force_n: float = 2.5
    lift_switch_s: float = 0.002

    def __post_init__(self) -> None:
        for name in ("stiffness_n_per_m", "travel_m", "slider_mass_kg"):
            if not getattr(self, name) > 0:
                raise ValueError(f"PenHolder.{name} must be positive")
        for name in ("preload_n", "damping_n_s_per_m", "lift_force_n", "lift_switch_s"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"PenHolder.{name} must be non-negative")

    @property
    def has_lift(self) -> bool:
        """Whether the holder has a pen lift (``lift_force_n > 0``; :mod:`robots.pen_lift`)."""
        return self.lift_force_n > 0.0

    def to_dict(self) -> dict:
        """The holder's figures by field name (the report's ``pen_holder``)."""
        return asdict(self)


@dataclass
class Scene:
    """The plant of one robot scene and the handles the planners and the simulation use.

    Attributes
    ----------
    spec : RobotSpec
    builder : DiagramBuilder or None
        The builder the plant and scene graph were added to (not yet built); None for a bare
        plant (``with_scene_graph=False``).
    plant : MultibodyPlant
    scene_graph : SceneGraph or None
    arm : ModelInstanceIndex
        The arm's model instance (the pen body belongs to it; positions = the arm's joints).
    flange_frame, pen_tip_frame : Frame
        The flange and the pen-tip frame (tip frame z along the pen, pointing away from the
        flange).
    pen_body : RigidBody
    tip_geometry : GeometryId or None
        The contact sphere at the pen tip (None without ``with_contact``).
    table_body : RigidBody or None
        The table (welded to the world), when built ``with_table``.
    paper_geometry : GeometryId or None
        The paper's collision box, when built ``with_table``.
    paper_z : float
        Height of the paper surface (m).
    contact : ContactSettings
    holder : PenHolder or None
        The spring-loaded pen holder (None: a rigid pen).
    holder_joint : PrismaticJoint or None
        The holder's joint (its model instance :attr:`holder_instance`), position = compression (m).
    """

    spec: RobotSpec
    builder: DiagramBuilder | None
    plant: MultibodyPlant
    scene_graph: SceneGraph | None
    arm: ModelInstanceIndex
    flange_frame: Frame
    pen_tip_frame: Frame
    pen_body: RigidBody
    tip_geometry: GeometryId | None
    table_body: RigidBody | None
    paper_geometry: GeometryId | None
    paper_z: float
    contact: ContactSettings = field(default_factory=ContactSettings)
    holder: PenHolder | None = None
    holder_joint: PrismaticJoint | None = None

    @property
    def holder_instance(self) -> ModelInstanceIndex | None:
        """The holder's model instance (``pen_holder``: its slider and joint); None for a rigid pen."""
        return None if self.holder_joint is None else self.holder_joint.model_instance()


def _contact_properties(contact: ContactSettings) -> ProximityProperties:
    props = ProximityProperties()
    # Point contact combines stiffnesses in series: k = k1 k2 / (k1 + k2); equal halves of
    # twice the target give the target.
    AddContactMaterial(
        dissipation=contact.hunt_crossley_dissipation,
        point_stiffness=2.0 * contact.point_stiffness,
        friction=CoulombFriction(*contact.friction),
        properties=props,
    )
    return props


def _add_holder(
    plant: MultibodyPlant, pen_body: RigidBody, holder: PenHolder, length_m: float
) -> tuple[RigidBody, PrismaticJoint]:
    """The holder's slider (own model instance) on a prismatic joint along the pen axis, its
    preloaded spring and damping; the slider's frame is the pen's at zero compression."""
    instance = plant.AddModelInstance("pen_holder")
    m, r = holder.slider_mass_kg, 0.004  # the nib and slider as a 4 mm ball near the tip
    slider = plant.AddRigidBody(
        PEN_SLIDER,
        instance,
        SpatialInertia.MakeFromCentralInertia(m, [0.0, 0.0, length_m - r], RotationalInertia(*(3 * [0.4 * m * r * r]))),
    )
    joint = plant.AddJoint(
        PrismaticJoint(
            "pen_holder_joint",
            pen_body.body_frame(),
            slider.body_frame(),
            [0.0, 0.0, -1.0],
            0.0,
            holder.travel_m,
            holder.damping_n_s_per_m,
        )
    )
    k = holder.stiffness_n_per_m
    # force on the slider -k (x - x0) with x0 = -preload / k: the preload at the stop x = 0.
    plant.AddForceElement(PrismaticSpring(joint, -holder.preload_n / k, k))
    if holder.has_lift:  # the pen lift's solenoid: a force along the joint
        plant.AddJointActuator("pen_lift", joint)
    return slider, joint


def _add_pen(
    plant: MultibodyPlant,
    spec: RobotSpec,
    arm: ModelInstanceIndex,
    flange: Frame,
    contact: ContactSettings | None,
    mass_kg: float | None = None,
    holder: PenHolder | None = None,
) -> tuple[RigidBody, Frame, GeometryId | None, tuple[RigidBody, PrismaticJoint] | None]:
    pen = spec.pen
    mass = pen.mass_kg if mass_kg is None else float(mass_kg)
    if holder is not None:
        if not 0.0 < holder.slider_mass_kg < mass:
            raise ValueError(
                f"the holder's slider ({holder.slider_mass_kg} kg) must be lighter than the pen ({mass} kg)"
            )
        mass -= holder.slider_mass_kg
    if mass > 0.0:
        inertia = SpatialInertia.SolidCylinderWithMassAboutEnd(mass, pen.radius_m, pen.length_m, [0.0, 0.0, 1.0])
    else:  # a massless pen (a controller's nominal model, which does not know the pen)
        inertia = SpatialInertia.Zero()
    body = plant.AddRigidBody(PEN_BODY, arm, inertia)
    plant.WeldFrames(flange, body.body_frame(), RigidTransform())
    held = _add_holder(plant, body, holder, pen.length_m) if holder is not None else None
    nib = body if held is None else held[0]
    tip = plant.AddFrame(FixedOffsetFrame(PEN_TIP_FRAME, nib.body_frame(), RigidTransform([0.0, 0.0, pen.length_m])))
    tip_geometry = None
    if plant.geometry_source_is_registered():
        cone = min(0.015, 0.5 * pen.length_m)
        barrel = pen.length_m - cone
        plant.RegisterVisualGeometry(
            body, RigidTransform([0, 0, 0.5 * barrel]), Cylinder(pen.radius_m, barrel), "pen_barrel", np.array(PEN_RGBA)
        )
        plant.RegisterVisualGeometry(
            nib,
            RigidTransform([0, 0, barrel + 0.5 * cone]),
            Cylinder(0.4 * pen.radius_m, cone),
            "pen_nib",
            np.array(PEN_TIP_RGBA),
        )
        centre = RigidTransform([0.0, 0.0, pen.length_m - pen.tip_radius_m])
        plant.RegisterVisualGeometry(nib, centre, Sphere(pen.tip_radius_m), "pen_tip_visual", np.array(PEN_TIP_RGBA))
        if contact is not None:
            tip_geometry = plant.RegisterCollisionGeometry(
                nib, centre, Sphere(pen.tip_radius_m), "pen_tip_collision", _contact_properties(contact)
            )
    return body, tip, tip_geometry, held


def _add_table(plant: MultibodyPlant, spec: RobotSpec, contact: ContactSettings) -> tuple[RigidBody, GeometryId | None]:
    table = spec.table
    instance = plant.AddModelInstance("table")
    body = plant.AddRigidBody("table", instance, SpatialInertia.SolidBoxWithMass(20.0, 1.0, 1.0, table.thickness_m))
    plant.WeldFrames(plant.world_frame(), body.body_frame(), RigidTransform([0.0, 0.0, table.top_z]))
    paper_geometry = None
    if plant.geometry_source_is_registered():
        (x0, x1), (y0, y1) = table.x_range, table.y_range
        slab = Box(x1 - x0, y1 - y0, table.thickness_m)
        X_slab = RigidTransform([0.5 * (x0 + x1), 0.5 * (y0 + y1), -0.5 * table.thickness_m])
        plant.RegisterVisualGeometry(body, X_slab, slab, "table_visual", np.array(TABLE_RGBA))
        plant.RegisterCollisionGeometry(body, X_slab, slab, "table_collision", _contact_properties(contact))
        area = spec.writing_area
        right, up, normal = np.asarray(area.right), np.asarray(area.up), area.normal
        R = np.column_stack([right, up, normal])
        w = area.size_m[0] + 2 * contact.paper_margin_m
        h = area.size_m[1] + 2 * contact.paper_margin_m
        sheet = Box(w, h, area.thickness_m)
        centre = np.asarray(area.centre) - 0.5 * area.thickness_m * normal - np.array([0.0, 0.0, table.top_z])
        X_paper = RigidTransform(RotationMatrix(R), centre)
        plant.RegisterVisualGeometry(body, X_paper, sheet, "paper_visual", np.array(PAPER_RGBA))
        paper_geometry = plant.RegisterCollisionGeometry(
            body, X_paper, sheet, "paper_collision", _contact_properties(contact)
        )
    return body, paper_geometry


def _filter_collisions(
    plant: MultibodyPlant,
    scene_graph: SceneGraph,
    arm: ModelInstanceIndex,
    pen_bodies: list[RigidBody],
    table_body: RigidBody | None,
    paper: GeometryId | None,
) -> None:
    pen_indices = {b.index() for b in pen_bodies}
    arm_ids: list[GeometryId] = []
    for index in plant.GetBodyIndices(arm):
        if index not in pen_indices:
            arm_ids.extend(plant.GetCollisionGeometriesForBody(plant.get_body(index)))
    pen_ids = [g for b in pen_bodies for g in plant.GetCollisionGeometriesForBody(b)]
    decl = CollisionFilterDeclaration().ExcludeWithin(GeometrySet(arm_ids + pen_ids))
    if table_body is not None:
        env_ids = list(plant.GetCollisionGeometriesForBody(table_body))
        table_only = [g for g in env_ids if g != paper]
        decl = decl.ExcludeBetween(GeometrySet(arm_ids), GeometrySet(env_ids))
        if table_only:
            decl = decl.ExcludeBetween(GeometrySet(pen_ids), GeometrySet(table_only))
    scene_graph.collision_filter_manager().Apply(decl)


def _keep_only_geometry(plant: MultibodyPlant, scene_graph: SceneGraph, keep: set) -> None:
    """Remove every geometry of ``plant`` (any role) but those in ``keep`` from ``scene_graph``."""
    inspector = scene_graph.model_inspector()
    for g in inspector.GetAllGeometryIds():
        if g not in keep and inspector.BelongsToSource(g, plant.get_source_id()):
            scene_graph.RemoveGeometry(plant.get_source_id(), g)


def _add_arm(
    spec: RobotSpec, time_step: float, builder: DiagramBuilder | None, with_scene_graph: bool
) -> tuple[DiagramBuilder | None, MultibodyPlant, SceneGraph | None, ModelInstanceIndex]:
    """A plant (in ``builder`` with a scene graph, or bare) holding the arm's URDF, its base
    welded at the registry's pose; returns the builder, plant, scene graph and arm instance."""
    if with_scene_graph:
        builder = builder or DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step)
        parser = Parser(plant, scene_graph)
    else:
        if builder is not None:
            raise ValueError("a bare plant (with_scene_graph=False) is not added to a builder")
        plant, scene_graph = MultibodyPlant(time_step), None
        parser = Parser(plant)
    parser.SetAutoRenaming(True)
    arm = parser.AddModels(str(spec.urdf))[0]
    X_WB = RigidTransform(RollPitchYaw(*spec.base_rpy), np.asarray(spec.base_xyz, float))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(spec.base_link, arm), X_WB)
    return builder, plant, scene_graph, arm


def _check_joint_names(plant: MultibodyPlant, arm: ModelInstanceIndex, spec: RobotSpec) -> None:
    """RuntimeError unless the arm's one-dof joints are the registry's, in its order."""
    names = [plant.get_joint(j).name() for j in plant.GetJointIndices(arm) if plant.get_joint(j).num_positions() == 1]
    if tuple(names) != tuple(spec.joint_names):
        raise RuntimeError(f"{spec.name}: URDF joints {names} differ from the registry's {list(spec.joint_names)}")


def build_scene(
    spec: RobotSpec,
    *,
    time_step: float = 0.0,
    builder: DiagramBuilder | None = None,
    with_table: bool = True,
    with_contact: bool = True,
    contact: ContactSettings | None = None,
    with_scene_graph: bool = True,
    finalize: bool = True,
    pen_mass_kg: float | None = None,
    holder: PenHolder | None = None,
    contact_geometry_only: bool = False,
) -> Scene:
    """Build the arm (base welded), the pen on its flange and optionally the table and paper.

    Parameters
    ----------
    spec : RobotSpec
        The robot.
    time_step : float
        0 for a continuous plant (planning), e.g. 0.001 for a discrete simulation plant.
    builder : DiagramBuilder, optional
        Add the plant and scene graph to this builder (a new one by default).
    with_table : bool
        Add the table and the paper (welded to the world).
    with_contact : bool
        Give the pen tip its contact sphere (collision geometry).
    contact : ContactSettings, optional
        Contact material and paper margin (defaults: :class:`ContactSettings`).
    with_scene_graph : bool
        False: a bare plant without geometry (no builder, no scene graph), e.g. the
        controller's model of arm + pen; ``builder`` must then be None.
    finalize : bool
        Finalize the plant (point contact model is set before).
    pen_mass_kg : float, optional
        The pen's mass (kg); default ``spec.pen.mass_kg``. 0 gives a massless pen, e.g. for a
        controller's nominal model that does not know the pen.
    holder : PenHolder, optional
        Mount the nib on a spring-loaded holder (the simulation plant); default a rigid pen.
    contact_geometry_only : bool
        Keep no geometry but the tip's and the paper's collision shapes (the simulation
        plant; the same contacts: see the module notes).

    Returns
    -------
    Scene
    """
    contact = contact or ContactSettings()
    builder, plant, scene_graph, arm = _add_arm(spec, time_step, builder, with_scene_graph)
    flange = plant.GetFrameByName(spec.flange_frame, arm)
    pen_contact = contact if with_contact else None
    pen_body, tip_frame, tip_geometry, held = _add_pen(plant, spec, arm, flange, pen_contact, pen_mass_kg, holder)
    table_body, paper_geometry = _add_table(plant, spec, contact) if with_table else (None, None)
    if scene_graph is not None:
        pen_bodies = [pen_body] if held is None else [pen_body, held[0]]
        _filter_collisions(plant, scene_graph, arm, pen_bodies, table_body, paper_geometry)
        if contact_geometry_only:
            _keep_only_geometry(plant, scene_graph, {tip_geometry, paper_geometry})
    plant.set_contact_model(ContactModel.kPoint)
    if finalize:
        plant.Finalize()
    _check_joint_names(plant, arm, spec)
    return Scene(
        spec=spec,
        builder=builder,
        plant=plant,
        scene_graph=scene_graph,
        arm=arm,
        flange_frame=flange,
        pen_tip_frame=tip_frame,
        pen_body=pen_body,
        tip_geometry=tip_geometry,
        table_body=table_body,
        paper_geometry=paper_geometry,
        paper_z=spec.writing_area.z,
        contact=contact,
        holder=holder,
        holder_joint=None if held is None else held[1],
    )
