"""Pictures of a simulated run: a self-contained meshcat replay and a PNG for a person.

* :func:`record_html` replays a :class:`~robots.simulate.SimResult` in Drake's Meshcat
  (headless: it listens on an ephemeral port of ``localhost`` only and nobody needs to
  connect) and writes ``meshcat.StaticHtml()`` (the same bytes, built faster:
  :func:`static_html`): one HTML file with every script inlined, playable offline. The
  robot, the pen, the table and the paper are the scene's illustration geometry posed at the
  simulated joints, ``fps`` frames per second. Meshcat recordings keep
  transforms and properties, not objects added mid-run, so the ink is made up front: the ink
  strokes are cut into chunks of ``ink_chunk_s`` of simulated time, each chunk a flat ribbon
  (a triangle mesh ``ink_width_m`` wide, just above the paper) that is hidden at the start of
  the recording and shown from the time its last sample was inked. The planned pen-down path
  can be shown as a thin line for comparison (``show_plan``).
* :func:`draw_picture` (:func:`draw_run_picture` for a simulated run) draws the input image
  with the predicted pen path over it (start marked) beside the simulated ink on the paper (mm, with the planned path), labelled, with
  OpenCV only.

Both write to a temporary file in the target folder and rename it when complete.
"""

from __future__ import annotations

import dataclasses
import io
import logging
import math
import os
import time
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np
from pydrake.geometry import (
    Meshcat,
    MeshcatParams,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    Rgba,
    Role,
)
from pydrake.systems.framework import DiagramBuilder

from common.files import atomic_write_bytes
from robots.measure import paper_coordinates, resample_polyline, runs
from robots.registry import RobotSpec
from robots.scene import build_scene

if TYPE_CHECKING:
    from robots.sim_result import SimResult

__all__ = [
    "ReplayInfo",
    "record_html",
    "Recorder",
    "static_html",
    "draw_picture",
    "draw_run_picture",
    "ink_on_paper_mm",
    "planned_on_paper_mm",
    "INK_RGBA",
]

INK_RGBA = (0.05, 0.10, 0.55, 1.0)
PLAN_RGBA = (0.85, 0.20, 0.20, 1.0)


@dataclass(frozen=True)
class ReplayInfo:
    """What :func:`record_html` wrote.

    Attributes
    ----------
    path : Path
    size_bytes : int
    frames : int
        Recorded frames.
    ink_chunks : int
        Ink meshes (each appears at its own time).
    duration_s : float
        Length of the replay (simulated time, s).
    build_s, record_s, write_s : float
        Wall times: building the scene and the ink, recording the frames, StaticHtml and the
        file write.
    """

    path: Path
    size_bytes: int
    frames: int
    ink_chunks: int
    duration_s: float
    build_s: float
    record_s: float
    write_s: float


def runs_of_values(values: np.ndarray) -> list[tuple[int, int]]:
    """Index ranges ``[start, end)`` of the runs of equal consecutive values in a (S,) array."""
    v = np.asarray(values)
    if len(v) == 0:
        return []
    cut = np.flatnonzero(v[1:] != v[:-1]) + 1
    edges = np.r_[0, cut, len(v)]
    return list(zip(edges[:-1].tolist(), edges[1:].tolist()))


def ink_on_paper_mm(result: SimResult, spec: RobotSpec) -> list[np.ndarray]:
    """The ink strokes in paper coordinates (u right, v up from the area's centre), mm."""
    return [paper_coordinates(s, spec.writing_area) * 1e3 for s in result.ink]


def planned_on_paper_mm(result: SimResult, spec: RobotSpec) -> list[np.ndarray]:
    """The planned pen-down runs of the tip in paper coordinates (mm)."""
    return [paper_coordinates(result.planned_tip[a:b], spec.writing_area) * 1e3 for a, b in runs(result.pen_down)]


def _ribbon(points: np.ndarray, normal: np.ndarray, width: float) -> tuple[np.ndarray, np.ndarray]:
    """A flat ribbon (vertices (3, 2M), faces (3, 2(M-1))) of ``width`` along points (M, 3)."""
    p = np.asarray(points, float)
    if len(p) == 1:
        p = np.vstack([p, p + 1e-5 * np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])])
    t = np.gradient(p, axis=0)
    t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-12)
    side = np.cross(normal, t)
    side /= np.maximum(np.linalg.norm(side, axis=1, keepdims=True), 1e-12)
    left, right = p + 0.5 * width * side, p - 0.5 * width * side
    V = np.empty((2 * len(p), 3))
    V[0::2], V[1::2] = left, right
    k = np.arange(len(p) - 1)
    F = np.concatenate(
        [np.stack([2 * k, 2 * k + 1, 2 * k + 2], axis=1), np.stack([2 * k + 1, 2 * k + 3, 2 * k + 2], axis=1)]
    )
    return np.asfortranarray(V.T), np.asfortranarray(F.T.astype(np.int32))


_CAS_PREAMBLE = (
    "casAssets = {};\n\n"
    "          MeshCat.THREE.DefaultLoadingManager.setURLModifier(url => {\n"
    "              if (url in casAssets) {\n"
    "                  return casAssets[url];\n"
    "              }\n"
    "              return url;\n"
    "          });\n\n"
)


def static_html(meshcat: Meshcat) -> str:
    """``meshcat.StaticHtml()``, the same bytes, built from ``meshcat.StaticZip()``.

    Drake 1.51's StaticHtml inlines meshcat.js (2.2 MB) and then edits the page with a regular
    expression over all of it (~100-190 ms a call); StaticZip gives the page and the script
    apart (~15-30 ms). The script is inlined here with a plain replacement and the asset
    loader's preamble added as StaticHtml adds it (tests/robots/test_replay.py checks the
    bytes against StaticHtml). Any other layout (e.g. meshes as separate assets) falls back to
    StaticHtml.
    """
    zf = zipfile.ZipFile(io.BytesIO(meshcat.StaticZip()))
    names = zf.namelist()
    assets = [n for n in names if n != "meshcat.html"]
    if "meshcat.html" not in names or len(assets) != 1:
        return meshcat.StaticHtml()
    html = zf.read("meshcat.html").decode("utf-8")
    tag = f'<script type="text/javascript" src="{assets[0]}"></script>'
    anchor = "    \nfetch("
    if html.count(tag) != 1 or anchor not in html or "casAssets" in html:
        return meshcat.StaticHtml()
    script = zf.read(assets[0]).decode("utf-8")
    html = html.replace(tag, '<script type="text/javascript">' + script + "</script>")
    return html.replace(anchor, "    " + _CAS_PREAMBLE + "fetch(", 1)


class Recorder:
    """A headless Meshcat with the robot's scene and visualizer, built once, recording runs.

    :func:`record_html` builds one per call; a :class:`handwriting.pipeline.Pipeline` keeps
    one, so that later runs do not pay for Meshcat's server and the scene again (~0.1 s).
    Each :meth:`record` clears the previous run's ink, plan line and recording first, so it
    writes what a fresh recorder would.

    Parameters
    ----------
    spec : RobotSpec
    fps : float
        Frames per second of the recordings.
    """

    def __init__(self, spec: RobotSpec, fps: float = 30.0):
        if not (math.isfinite(fps) and fps > 0):
            raise ValueError(f"fps must be a positive number, got {fps!r}")
        self.spec, self.fps = spec, float(fps)
        drake_log = logging.getLogger("drake")
        level = drake_log.level
        drake_log.setLevel(logging.WARNING)  # no "Meshcat listening ..." line on the user's terminal
        try:
            self.meshcat = Meshcat(MeshcatParams(host="localhost", port=0))
        finally:
            drake_log.setLevel(level)
        builder = DiagramBuilder()
        self.scene = build_scene(spec, builder=builder, with_contact=False)
        self.visualizer = MeshcatVisualizer.AddToBuilder(
            builder,
            self.scene.scene_graph,
            self.meshcat,
            MeshcatVisualizerParams(publish_period=1.0 / fps, role=Role.kIllustration, prefix="scene"),
        )
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        self.plant_context = self.scene.plant.GetMyMutableContextFromRoot(self.context)
        self.vis_context = self.visualizer.GetMyContextFromRoot(self.context)

    def record(
        self,
        result: SimResult,
        path: str | os.PathLike,
        *,
        ink_width_m: float = 0.8e-3,
        ink_chunk_s: float = 0.05,
        show_plan: bool = False,
        camera: tuple[Sequence[float], Sequence[float]] | None = None,
        ink_rgba: tuple[float, float, float, float] = INK_RGBA,
    ) -> ReplayInfo:
        """Write a self-contained replay of ``result`` to ``path``; see :func:`record_html`."""
        spec = self.spec
        if result.robot != spec.name or tuple(result.joint_names) != tuple(spec.joint_names):
            raise ValueError(f"the simulated run is of {result.robot!r}, not of {spec.name!r}")
        for name, value in (("ink_width_m", ink_width_m), ("ink_chunk_s", ink_chunk_s)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        path = Path(path)
        t0 = time.perf_counter()
        self.meshcat.Delete("/ink")
        self.meshcat.Delete("/plan")
        self.visualizer.DeleteRecording()
        chunks = self._add_ink(result, ink_width_m, ink_chunk_s, ink_rgba)
        if show_plan:
            self._add_plan(result)
        self._set_camera(camera)
        build = time.perf_counter() - t0

        t1 = time.perf_counter()
        n_frames = self._record_frames(result, chunks)
        record = time.perf_counter() - t1

        t2 = time.perf_counter()
        html = static_html(self.meshcat).encode("utf-8")
        atomic_write_bytes(path, html)
        write = time.perf_counter() - t2
        return ReplayInfo(
            path=path,
            size_bytes=len(html),
            frames=n_frames,
            ink_chunks=len(chunks),
            duration_s=float(result.times[-1]),
            build_s=build,
            record_s=record,
            write_s=write,
        )

    def _add_ink(
        self, result: SimResult, ink_width_m: float, ink_chunk_s: float, ink_rgba: tuple[float, float, float, float]
    ) -> list[tuple[str, float]]:
        """The ink ribbons, one mesh per chunk: (name, time it appears) each."""
        area = self.spec.writing_area
        normal = area.normal
        lift = area.z + 0.15e-3  # ink just above the paper surface
        chunks: list[tuple[str, float]] = []
        for i, (stroke, times) in enumerate(zip(result.ink, result.ink_times)):
            on_paper = stroke - np.outer(stroke @ normal - lift, normal)
            chunk_of = np.floor((times - times[0]) / ink_chunk_s + 1e-9).astype(int)
            for j, (a, b) in enumerate(runs_of_values(chunk_of)):
                # One sample of overlap with the next chunk, so the ribbon has no gaps.
                seg = on_paper[a : min(b + 1, len(times))]
                seg = resample_polyline(seg, 0.3e-3) if len(seg) > 1 else seg
                V, F = _ribbon(seg, normal, ink_width_m)
                name = f"/ink/stroke_{i:03d}/chunk_{j:04d}"
                self.meshcat.SetTriangleMesh(name, V, F, Rgba(*ink_rgba))
                chunks.append((name, float(times[b - 1])))
        return chunks

    def _add_plan(self, result: SimResult) -> None:
        area = self.spec.writing_area
        normal = area.normal
        for i, (a, b) in enumerate(runs(result.pen_down)):
            p = result.planned_tip[a:b]
            p = p - np.outer(p @ normal - (area.z + 0.05e-3), normal)  # under the ink
            if len(p) >= 2:
                self.meshcat.SetLine(
                    f"/plan/stroke_{i:03d}", np.asfortranarray(resample_polyline(p, 0.5e-3).T), 1.0, Rgba(*PLAN_RGBA)
                )

    def _set_camera(self, camera: tuple[Sequence[float], Sequence[float]] | None) -> None:
        if camera is None:
            c = np.asarray(self.spec.writing_area.centre, float)
            target = c + np.array([-0.18, 0.0, 0.12])
            eye = c + np.array([0.45, -0.6, 0.45])
        else:
            eye, target = np.asarray(camera[0], float), np.asarray(camera[1], float)
        self.meshcat.SetCameraPose(eye, target)

    def _record_frames(self, result: SimResult, chunks: list[tuple[str, float]]) -> int:
        """Pose the arm at every frame and record it; the ink chunks appear at their times."""
        fps = self.fps
        self.visualizer.StartRecording(False)
        times = result.times
        frame_times = np.arange(0.0, times[-1] + 0.5 / fps, 1.0 / fps)
        for i, tf in enumerate(frame_times):
            k = int(np.clip(np.searchsorted(times, tf - 1e-9), 0, len(times) - 1))
            # Meshcat files a publish under frame floor(t fps): nudge the time into its own frame
            # (i / fps itself can round down into the previous one).
            self.context.SetTime((i + 1e-3) / fps)
            self.scene.plant.SetPositions(self.plant_context, result.q[k])
            self.visualizer.ForcedPublish(self.vis_context)
        for name, t_show in chunks:
            self.meshcat.SetProperty(name, "visible", False, time_in_recording=0.0)
            self.meshcat.SetProperty(name, "visible", True, time_in_recording=t_show)
        self.visualizer.StopRecording()
        self.visualizer.PublishRecording()
        return len(frame_times)


def record_html(
    spec: RobotSpec,
    result: SimResult,
    path: str | os.PathLike,
    *,
    fps: float = 30.0,
    ink_width_m: float = 0.8e-3,
    ink_chunk_s: float = 0.05,
    show_plan: bool = False,
    camera: tuple[Sequence[float], Sequence[float]] | None = None,
    ink_rgba: tuple[float, float, float, float] = INK_RGBA,
    recorder: Recorder | None = None,
) -> ReplayInfo:
    """Write a self-contained meshcat replay of ``result`` to ``path`` (an ``.html`` file).

    Parameters
    ----------
    spec : RobotSpec
        The robot that was simulated.
    result : SimResult
    path : str or PathLike
        The HTML file (its folder must exist); written atomically.
    fps : float
        Frames per second of the recording.
    ink_width_m : float
        Width of the drawn ink (m).
    ink_chunk_s : float
        Simulated time covered by one ink mesh (the ink appears in steps this long).
    show_plan : bool
        Also draw the planned pen-down path as a thin line on the paper. Off by default: a
        WebGL line is at least a pixel wide at any distance and hides the (thinner on screen)
        ink when the camera is far; drawing.png compares ink and plan.
    camera : ((x, y, z), (x, y, z)), optional
        Camera position and target in the world (m); default: a view of the writing area from
        the front right, the whole arm in view.
    ink_rgba : (r, g, b, a)
        Colour of the ink (0-1).
    recorder : Recorder, optional
        A recorder of ``spec`` at ``fps`` to reuse (default: a new one, ~0.1 s).

    Returns
    -------
    ReplayInfo (``build_s`` includes building a new recorder)

    Raises
    ------
    ValueError
        ``result`` is not a run of ``spec``, a recorder of another robot or rate, or a bad
        setting.
    """
    t0 = time.perf_counter()
    if recorder is None:
        if not (math.isfinite(fps) and fps > 0):
            raise ValueError(f"fps must be a positive number, got {fps!r}")
        if result.robot != spec.name:
            raise ValueError(f"the simulated run is of {result.robot!r}, not of {spec.name!r}")
        recorder = Recorder(spec, fps)
    elif recorder.spec.name != spec.name or recorder.fps != float(fps):
        raise ValueError(
            f"the recorder is for {recorder.spec.name!r} at {recorder.fps:g} fps, not {spec.name!r} at {fps:g} fps"
        )
    setup = time.perf_counter() - t0
    info = recorder.record(
        result,
        path,
        ink_width_m=ink_width_m,
        ink_chunk_s=ink_chunk_s,
        show_plan=show_plan,
        camera=camera,
        ink_rgba=ink_rgba,
    )
    return dataclasses.replace(info, build_s=info.build_s + setup)


# --------------------------------------------------------------------------------------------
# drawing.png
# --------------------------------------------------------------------------------------------

_PANEL = 360  # panel size (px)
_LABEL_H = 34


def _as_bgr(image: np.ndarray) -> np.ndarray:
    """Any (H, W), (H, W, 3) RGB or (H, W, 4) RGBA image (uint8, or float in [0, 1]) as BGR uint8."""
    img = np.asarray(image)
    if img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] not in (3, 4)) or min(img.shape[:2]) < 1:
        raise ValueError(f"image must have shape (H, W), (H, W, 3) or (H, W, 4), got {img.shape}")
    if img.dtype != np.uint8:
        f = np.nan_to_num(img.astype(float), nan=0.0)
        hi = 255.0 if f.max() > 1.0 + 1e-6 else 1.0
        img = np.clip(np.round(f / hi * 255.0), 0, 255).astype(np.uint8)
    if img.ndim == 2:
        return cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    if img.shape[2] == 4:
        rgb = img[..., :3].astype(float)
        a = img[..., 3:4].astype(float) / 255.0
        img = np.clip(rgb * a + 255.0 * (1.0 - a), 0, 255).astype(np.uint8)  # over white
    return cv2.cvtColor(img[..., :3], cv2.COLOR_RGB2BGR)


def _as_strokes(path: np.ndarray | Sequence[np.ndarray] | None) -> list[np.ndarray]:
    if path is None:
        return []
    if isinstance(path, np.ndarray):
        path = [path] if path.ndim == 2 else list(path)
    out = []
    for s in path:
        a = np.asarray(s, float)
        if a.ndim != 2 or a.shape[1] != 2:
            raise ValueError(f"a path must be (N, 2) points, got {a.shape}")
        a = a[np.all(np.isfinite(a), axis=1)]
        if len(a):
            out.append(a)
    return out


def _label(panel: np.ndarray, text: str) -> np.ndarray:
    bar = np.full((_LABEL_H, panel.shape[1], 3), 255, np.uint8)
    cv2.putText(bar, text, (8, 23), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (30, 30, 30), 1, cv2.LINE_AA)
    return np.vstack([bar, panel])


def _polyline(canvas: np.ndarray, pts: np.ndarray, color: tuple[int, int, int], thickness: int) -> None:
    p = np.round(pts * 16).astype(np.int32).reshape(-1, 1, 2)  # 4 fractional bits
    if len(p) == 1:
        cv2.circle(canvas, tuple(int(v) for v in p[0, 0]), max(1, thickness) * 16, color, -1, cv2.LINE_AA, 4)
    else:
        cv2.polylines(canvas, [p], False, color, thickness, cv2.LINE_AA, 4)


def draw_picture(
    image: np.ndarray,
    predicted_path_px: np.ndarray | Sequence[np.ndarray] | None,
    ink_on_paper: Sequence[np.ndarray],
    path: str | os.PathLike,
    *,
    planned_on_paper: Sequence[np.ndarray] | None = None,
    title: str | None = None,
) -> Path:
    """Write ``drawing.png``: the input with the predicted path, and the simulated ink.

    The ink as arrays; :func:`draw_run_picture` draws a simulated run's ink and plan.

    Parameters
    ----------
    image : np.ndarray
        The input image: (H, W) grey, (H, W, 3) RGB or (H, W, 4) RGBA; uint8, or float in
        [0, 1].
    predicted_path_px : np.ndarray or sequence of np.ndarray, optional
        The predicted pen path in the input image's pixels (x right, y down): a (N, 2) array
        (e.g. the 301-point DMP roll-out mapped to the input image) or a list of strokes.
        Drawn in red over the image, its start marked with a green dot.
    ink_on_paper : sequence of np.ndarray
        The simulated ink strokes (M_i, 2) in paper coordinates (mm; u right, v up), e.g.
        :func:`ink_on_paper_mm`. Drawn dark blue on a white sheet with a 10 mm scale bar.
    path : str or PathLike
        The PNG file (its folder must exist); written atomically.
    planned_on_paper : sequence of np.ndarray, optional
        The planned pen-down path on the paper (mm), drawn thin and red under the ink.
    title : str, optional
        A line of text above both panels.

    Returns
    -------
    Path
    """
    src = _as_bgr(image)
    pred = _as_strokes(predicted_path_px)
    ink = _as_strokes(list(ink_on_paper))
    plan = _as_strokes(list(planned_on_paper) if planned_on_paper is not None else None)
    left = _input_panel(src, pred)
    right = _paper_panel(ink, plan)
    gap = np.full((left.shape[0], 12, 3), 255, np.uint8)
    out = np.hstack([left, gap, right])
    if title:
        out = _label(out, title)
    ok, png = cv2.imencode(".png", out)
    if not ok:
        raise ValueError("could not encode the picture as PNG")
    path = Path(path)
    atomic_write_bytes(path, png.tobytes())
    return path


def draw_run_picture(
    image: np.ndarray,
    predicted_path_px: np.ndarray | Sequence[np.ndarray] | None,
    result: SimResult,
    spec: RobotSpec,
    path: str | os.PathLike,
    *,
    title: str | None = None,
) -> Path:
    """:func:`draw_picture` of a simulated run: its ink (:func:`ink_on_paper_mm`) over its
    planned pen-down path (:func:`planned_on_paper_mm`), on ``spec``'s paper."""
    return draw_picture(
        image,
        predicted_path_px,
        ink_on_paper_mm(result, spec),
        path,
        planned_on_paper=planned_on_paper_mm(result, spec),
        title=title,
    )


def _input_panel(src: np.ndarray, pred: list[np.ndarray]) -> np.ndarray:
    """The left panel: the input (BGR) scaled to fit, the predicted path in red, its start green."""
    # Nearest neighbour keeps small images crisp.
    h, w = src.shape[:2]
    s = (_PANEL - 20) / max(h, w)
    big = cv2.resize(
        src,
        (max(1, round(w * s)), max(1, round(h * s))),
        interpolation=cv2.INTER_NEAREST if s >= 1.0 else cv2.INTER_AREA,
    )
    left = np.full((_PANEL, _PANEL, 3), 235, np.uint8)
    oy, ox = (_PANEL - big.shape[0]) // 2, (_PANEL - big.shape[1]) // 2
    left[oy : oy + big.shape[0], ox : ox + big.shape[1]] = big
    for stroke in pred:
        _polyline(left, stroke * s + [ox, oy], (40, 40, 220), 2)
    if pred:
        x0, y0 = pred[0][0] * s + [ox, oy]
        cv2.circle(left, (int(round(x0)), int(round(y0))), 6, (40, 170, 40), -1, cv2.LINE_AA)
    return _label(left, "input + predicted path (start: green)")


def _paper_panel(ink: list[np.ndarray], plan: list[np.ndarray]) -> np.ndarray:
    """The right panel: the ink on the paper (mm, u right, v up) over the plan, a 10 mm bar."""
    right = np.full((_PANEL, _PANEL, 3), 255, np.uint8)
    every = [p for p in ink + plan]
    if every:
        pts = np.concatenate(every)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
    else:
        lo, hi = np.array([-10.0, -10.0]), np.array([10.0, 10.0])
    span = float(max(hi[0] - lo[0], hi[1] - lo[1], 10.0))
    k = (_PANEL - 60) / span
    mid = 0.5 * (lo + hi)

    def to_px(p: np.ndarray) -> np.ndarray:
        return np.column_stack([_PANEL / 2 + (p[:, 0] - mid[0]) * k, _PANEL / 2 - (p[:, 1] - mid[1]) * k])

    for stroke in plan:
        _polyline(right, to_px(stroke), (60, 60, 230), 1)
    for stroke in ink:
        _polyline(right, to_px(stroke), (140, 25, 12), 3)
    if ink:
        x0, y0 = to_px(ink[0][:1])[0]
        cv2.circle(right, (int(round(x0)), int(round(y0))), 5, (40, 170, 40), -1, cv2.LINE_AA)
    bar = 10.0 * k
    cv2.line(right, (16, _PANEL - 16), (16 + int(round(bar)), _PANEL - 16), (30, 30, 30), 2)
    cv2.putText(right, "10 mm", (16, _PANEL - 24), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (30, 30, 30), 1, cv2.LINE_AA)
    cv2.rectangle(right, (0, 0), (_PANEL - 1, _PANEL - 1), (200, 200, 200), 1)
    return _label(right, f"simulated ink ({len(ink)} stroke{'' if len(ink) == 1 else 's'}; plan: red)")
