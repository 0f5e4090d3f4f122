"""Evaluation: the paper's DTW measure, Table 1 on freshly generated test sets, real handwriting.

* DTW: the paper's number for a pair of paths ``a`` (N points) and ``b`` (M points) is the
  accumulated dynamic-time-warping cost with Euclidean point distance divided by ``N + M`` (the
  older ``dtw`` Python package the authors used): about half the mean distance along the warping
  path. :func:`dtw_cost` (:mod:`common.dtw`, the one DTW, re-exported here) handles a batch of pairs at once with an anti-diagonal wavefront
  (each cell of an anti-diagonal depends only on the two diagonals before it), vectorised over
  the batch and the diagonal; :func:`dtw_cost_reference` is the plain O(N M) double loop it is
  tested against (they agree exactly: the same operations in the same order).
* Test sets (:func:`evaluate_model`): each of the five variants generated fresh with
  :func:`handwriting.datasets.make_dataset` from one seed (default :data:`DEFAULT_EVAL_SEED`,
  300 per digit = 3,000 samples, as the paper's noisy sets; the s-MNIST set is likewise a fresh
  3,000, not the 15 % split of the training file). Every prediction is the DMP's accurate
  roll-out (301 points), compared with the generated 301-point pen path. The ``human`` set
  (digits drawn the way people write them, :mod:`handwriting.human_digits`, already in the
  network frame) can be measured the same way (``--sets ...,human``).
* Real handwriting (:func:`evaluate_real`): the hand-traced MNIST file. ``mode="trace"``
  (``handwrite evaluate``'s default, with ``"trace-norefine"`` beside it): each image through
  :func:`handwriting.trace` (the product's whole image-to-path step: digits, network, shape
  refinement, the map back to the image), result rows ``handtraced-trace`` and
  ``handtraced-trace-norefine``. ``mode="preprocess"``
  (the default: the product's own path for any image): the image through
  :func:`handwriting.images.preprocess`, the prediction mapped back to MNIST pixels with the
  returned affine; ``mode="pad"``: the 28 x 28 image zero-padded by 6 px per side to 40 x 40
  (prediction - 6 = MNIST pixels). Both paths resampled to 301 points by arc length, then the
  same DTW measure, in MNIST pixels. Result rows: ``handtraced`` (preprocess) and
  ``handtraced-pad``.
* Styles: a model with style codes (:mod:`handwriting.models`) is asked for the ``"paper"``
  style on the five synthetic sets (their pen paths follow the paper's generator) and for its
  default style (``"human"`` for the shipped model) on real handwriting, unless a style is
  given; every result says which style it used (None for a model without styles).

The command line (``handwrite evaluate``: options, the run, the printed report, ``--record``) is
:mod:`handwriting.evaluate_cli`.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from common.dtw import dtw_cost, dtw_cost_reference
from common.files import atomic_write
from common.polyline import resample_arclength
from handwriting.errors import DatasetError
from handwriting.variants import ALL_VARIANTS, HUMAN_VARIANT, VARIANTS

if TYPE_CHECKING:  # pragma: no cover
    from handwriting.models import HandwritingModel

__all__ = [
    "dtw_cost",
    "dtw_cost_reference",
    "paper_measure",
    "resample_arclength",
    "VARIANTS",
    "TEST_SETS",
    "HUMAN_SET",
    "set_style",
    "real_set_name",
    "PAPER_TABLE1",
    "DEFAULT_EVAL_SEED",
    "SetResult",
    "evaluate_predictions",
    "evaluate_model",
    "load_traces",
    "Traces",
    "evaluate_real",
    "evaluate_real_traced",
    "draw_examples",
    "format_table",
    "results_json",
]

HUMAN_SET = HUMAN_VARIANT
"""The synthetic human-convention set (:mod:`handwriting.human_digits`), an optional test set."""
TEST_SETS: tuple[str, ...] = ALL_VARIANTS
DEFAULT_EVAL_SEED = 1000
REAL_SET = "handtraced"
"""Result name of the hand-traced set in ``preprocess`` mode (``handtraced-pad`` in ``pad`` mode)."""
REAL_MODES = ("preprocess", "pad", "trace", "trace-norefine")
"""``trace``: :func:`handwriting.trace` (the product's image-to-path step, refined);
``trace-norefine``: the same without refinement; ``preprocess`` / ``pad``: the network alone."""
REAL_MODE_GROUPS = {"trace": ("trace", "trace-norefine"), "both": ("preprocess", "pad"), "all": REAL_MODES}
"""``--real-mode`` values that stand for several rows (``trace``, the default: with and without
refinement)."""


def real_set_name(mode: str) -> str:
    """``"handtraced"`` for ``mode="preprocess"``, ``"handtraced-<mode>"`` for the others."""
    if mode not in REAL_MODES:
        raise DatasetError(f"unknown real-image mode {mode!r} (choose from {', '.join(REAL_MODES)})")
    return REAL_SET if mode == "preprocess" else f"{REAL_SET}-{mode}"


def set_style(model: Any, *, real: bool, variant: str | None = None) -> str | None:
    """The style a model is asked for by default: its default style on real handwriting; on a
    synthetic set the set's own convention (``"paper"`` for the paper's five, ``"human"`` for
    the human set) when the model has it, else its default; None for a model without styles."""
    styles = list(getattr(model, "styles", None) or [])
    if not styles:
        return None
    from handwriting.trained_model import HUMAN_STYLE, PAPER_STYLE

    default = getattr(model, "default_style", None) or styles[0]
    if real:
        return default
    want = HUMAN_STYLE if variant == HUMAN_SET else PAPER_STYLE
    return want if want in styles else default


def _predict(model: Any, x: np.ndarray, style: str | None) -> np.ndarray:
    return model.predict_trajectories(x) if style is None else model.predict_trajectories(x, style)


# Table 1 of the paper (pixels, mean and std): trained on clean s-MNIST only. One row per model,
# one (mean, std) per test set in the order of VARIANTS (the paper's column order).
_PAPER_ROWS: dict[str, tuple[tuple[float, float], ...]] = {
    "IMEDNet": ((0.22, 0.08), (0.56, 0.20), (1.66, 0.60), (0.35, 0.15), (2.32, 0.77)),
    "CIMEDNet frozen": ((0.26, 0.10), (0.54, 0.20), (1.48, 0.55), (0.47, 0.25), (2.19, 0.76)),
    "CIMEDNet end-to-end": ((0.19, 0.08), (0.36, 0.14), (1.02, 0.45), (0.36, 0.12), (1.93, 0.66)),
}
PAPER_TABLE1: dict[str, dict[str, tuple[float, float]]] = {
    model: dict(zip(VARIANTS, row, strict=True)) for model, row in _PAPER_ROWS.items()
}
"""``{model: {test set: (mean, std)}}``, px: Table 1 of the paper."""


def paper_best(variant: str) -> float:
    """The best (smallest) mean of the paper's three models on one test set, px."""
    return min(row[variant][0] for row in PAPER_TABLE1.values())


# --------------------------------------------------------------------------------------------
# DTW
# --------------------------------------------------------------------------------------------


def paper_measure(a: np.ndarray, b: np.ndarray, *, chunk: int = 512) -> np.ndarray:
    """The paper's DTW number: accumulated cost / (N + M), per pair ((B,) array or a float)."""
    a_arr = np.asarray(a)
    b_arr = np.asarray(b)
    return dtw_cost(a_arr, b_arr, chunk=chunk) / (a_arr.shape[-2] + b_arr.shape[-2])


dtw_distance = paper_measure


# --------------------------------------------------------------------------------------------
# Test sets
# --------------------------------------------------------------------------------------------


@dataclass
class SetResult:
    """The paper's DTW measure over one test set.

    Attributes
    ----------
    name : str
    mean, std : float
        Mean and population standard deviation over the samples, px.
    n : int
    per_digit : dict
        ``{digit: mean}`` (digits present only).
    values : (n,) array
        The per-sample measures, px.
    style : str, optional
        The style code the model was asked for (None: a model without styles).
    mode : str, optional
        Real handwriting only: one of :data:`REAL_MODES`.
    refined : bool
        The predicted DMPs were refined on the ink (:mod:`handwriting.refine`).
    """

    name: str
    mean: float
    std: float
    n: int
    per_digit: dict[int, float] = field(default_factory=dict)
    values: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    style: str | None = None
    mode: str | None = None
    refined: bool = False

    @classmethod
    def from_values(
        cls,
        name: str,
        values: np.ndarray,
        labels: np.ndarray,
        *,
        style: str | None = None,
        mode: str | None = None,
        refined: bool = False,
    ) -> SetResult:
        v = np.asarray(values, dtype=np.float64)
        lab = np.asarray(labels)
        per = {int(d): float(v[lab == d].mean()) for d in np.unique(lab)}
        return cls(name, float(v.mean()), float(v.std()), int(v.size), per, v, style, mode, refined)

    def to_dict(self, *, paper: bool = True) -> dict:
        d: dict[str, Any] = {"mean": round(self.mean, 4), "std": round(self.std, 4), "n": self.n, "style": self.style}
        if self.mode is not None:
            d["mode"] = self.mode
        d["refined"] = self.refined
        d["per_digit"] = {str(k): round(x, 4) for k, x in self.per_digit.items()}
        if paper and self.name in VARIANTS:
            d["paper"] = {m: {"mean": row[self.name][0], "std": row[self.name][1]} for m, row in PAPER_TABLE1.items()}
        return d


def evaluate_predictions(
    name: str,
    pred: np.ndarray,
    truth: np.ndarray,
    labels: np.ndarray,
    *,
    style: str | None = None,
    mode: str | None = None,
    refined: bool = False,
) -> SetResult:
    """The paper's measure between predicted and true (B, 301, 2) paths, as a :class:`SetResult`."""
    return SetResult.from_values(name, paper_measure(pred, truth), labels, style=style, mode=mode, refined=refined)


def evaluate_model(
    model: HandwritingModel,
    *,
    variants: Sequence[str] = VARIANTS,
    per_digit: int = 300,
    seed: int = DEFAULT_EVAL_SEED,
    progress: bool = False,
    on_set: Callable[[str], None] | None = None,
    style: str | None = None,
    refine: bool = False,
) -> dict[str, SetResult]:
    """Table 1 for one model: every variant generated fresh (``per_digit`` x 10, ``seed``).

    ``refine``: refine each predicted DMP on its image's ink (:func:`handwriting.refine.refine_batch`,
    as :func:`handwriting.trace` does) before rolling it out.

    ``variants``: any of :data:`TEST_SETS` (the paper's five and ``"human"``). ``style``: the
    style code to ask for on every set (None: :func:`set_style`, each set's own convention when
    the model has it, nothing for a model without styles; a model refuses a style it lacks).

    Returns ``{variant: SetResult}`` in the order given.
    """
    from handwriting.datasets import make_dataset

    out: dict[str, SetResult] = {}
    for v in variants:
        if v not in TEST_SETS:
            raise DatasetError(f"unknown test set {v!r} (choose from {', '.join(TEST_SETS)})")
        if on_set is not None:
            on_set(v)
        ds = make_dataset(v, per_digit=per_digit, seed=seed, progress=progress)
        st = set_style(model, real=False, variant=v) if style is None else style
        images = np.asarray(ds.images, dtype=np.float32)
        if refine:
            from handwriting.dmp import rollout
            from handwriting.refine import refine_batch

            pred = rollout(refine_batch(model.predict_dmp(images, st), images, model.dmp_config), model.dmp_config)
        else:
            pred = _predict(model, images, st)
        out[v] = evaluate_predictions(
            v, pred, np.asarray(ds.trajectories, dtype=np.float64), ds.labels, style=st, refined=refine
        )
    return out


# --------------------------------------------------------------------------------------------
# Real handwriting
# --------------------------------------------------------------------------------------------


@dataclass
class Traces:
    """Real digits with pen paths (the hand-traced MNIST evaluation file).

    Attributes
    ----------
    images : (N, 28, 28) uint8, white ink on black.
    labels : (N,) int64
    paths : list of (K_i, 2) float64 arrays, pen positions in 28 x 28 pixels (x right, y down).
    """

    images: np.ndarray
    labels: np.ndarray
    paths: list[np.ndarray]


def load_traces(path: Path | str) -> Traces:
    """Read a traced-digit ``.npz`` (``images``, ``labels``, ``offsets``, ``points``).

    Raises
    ------
    DatasetError
        Missing file or missing/inconsistent fields.
    """
    p = Path(path)
    if not p.is_file():
        raise DatasetError(f"traced-digit file {str(p)!r} does not exist")
    try:
        with np.load(p, allow_pickle=False) as z:
            missing = [k for k in ("images", "labels", "offsets", "points") if k not in z.files]
            if missing:
                raise DatasetError(
                    f"traced-digit file {str(p)!r} lacks the field{'s' if len(missing) > 1 else ''} "
                    f"{', '.join(missing)} (it holds {', '.join(z.files) or 'nothing'})"
                )
            images = np.asarray(z["images"])
            labels = np.asarray(z["labels"]).astype(np.int64)
            offsets = np.asarray(z["offsets"]).astype(np.int64)
            points = np.asarray(z["points"], dtype=np.float64)
    except DatasetError:
        raise
    except Exception as exc:  # noqa: BLE001 - zip, pickle and format errors alike
        raise DatasetError(f"traced-digit file {str(p)!r} cannot be read ({type(exc).__name__})") from None
    n = len(images)
    if (
        images.shape[1:] != (28, 28)
        or len(labels) != n
        or offsets.shape != (n + 1,)
        or points.ndim != 2
        or points.shape[1] != 2
        or offsets[0] != 0
        or offsets[-1] != len(points)
        or np.any(np.diff(offsets) < 1)
    ):
        raise DatasetError(f"traced-digit file {str(p)!r} has inconsistent fields")
    paths = [points[offsets[i] : offsets[i + 1]] for i in range(n)]
    return Traces(images.astype(np.uint8), labels, paths)


def real_inputs(traces: Traces, mode: str = "preprocess") -> tuple[np.ndarray, list[np.ndarray]]:
    """Network inputs (N, 40, 40) and the 2 x 3 affines network px -> MNIST px for each image."""
    if mode == "pad":
        from handwriting.mnist import pad_to_40

        shift = np.array([[1.0, 0.0, -6.0], [0.0, 1.0, -6.0]])
        return pad_to_40(traces.images), [shift] * len(traces.images)
    if mode == "preprocess":
        from handwriting.images import preprocess

        xs, affs = [], []
        for img in traces.images:
            x, a = preprocess(img, return_transform=True)
            xs.append(np.asarray(x, dtype=np.float32))
            affs.append(np.asarray(a, dtype=np.float64))
        return np.stack(xs), affs
    raise DatasetError(f"unknown real-image mode {mode!r} (choose from {', '.join(REAL_MODES)})")


def evaluate_real(
    model: HandwritingModel,
    path: Path | str,
    *,
    mode: str = "preprocess",
    n_points: int = 301,
    style: str | None = None,
) -> SetResult:
    """The paper's DTW measure on real handwriting, in MNIST pixels (see the module text).

    ``style``: the style code to ask for (None: the model's default style, nothing for a model
    without styles). The result is named :func:`real_set_name` of ``mode``.
    """
    name = real_set_name(mode)
    traces = load_traces(path)
    style = set_style(model, real=True) if style is None else style
    a, b = _real_paths(model, traces, mode, style, n_points)
    return evaluate_predictions(name, a, b, traces.labels, style=style, mode=mode, refined=mode == "trace")


def evaluate_real_traced(
    model: HandwritingModel, path: Path | str, *, n_points: int = 301, style: str | None = None
) -> dict[str, SetResult]:
    """:func:`evaluate_real` of the modes ``trace`` and ``trace-norefine`` (in that order) from
    one pass of the product: refinement starts from the network's paths, which are the
    ``trace-norefine`` row (the same floats as its own pass, at half the cost)."""
    traces = load_traces(path)
    style = set_style(model, real=True) if style is None else style
    before, after, truth = _real_trace_paths(model, traces, style, n_points)
    return {
        real_set_name(mode): evaluate_predictions(
            real_set_name(mode), pred, truth, traces.labels, style=style, mode=mode, refined=mode == "trace"
        )
        for mode, pred in (("trace", after), ("trace-norefine", before))
    }


def _traced_real(model: Any, traces: Traces, style: str | None, refine: bool) -> list[Any]:
    """:func:`handwriting.tracing.trace_images_details` of the traced set's images (one
    :class:`handwriting.tracing.Traced` each), warning on stderr of those the product refused."""
    from handwriting.tracing import trace_images_details

    traced, refused = trace_images_details(traces.images, model, style, refine)
    if refused:
        print(
            f"handwrite: warning: {refused} of {len(traced)} images refused as holding no digit; "
            "traced as one digit through preprocess",
            file=sys.stderr,
        )
    return traced


def _resampled(paths: Sequence[np.ndarray], n_points: int) -> np.ndarray:
    """(N, n_points, 2): each path resampled to ``n_points`` by arc length."""
    return np.stack([resample_arclength(p, n_points) for p in paths])


def _real_paths(
    model: Any, traces: Traces, mode: str, style: str | None, n_points: int = 301
) -> tuple[np.ndarray, np.ndarray]:
    """Predicted and traced paths of ``traces`` in MNIST pixels, both resampled to ``n_points``
    by arc length: (N, n_points, 2) each."""
    from handwriting.affine import map_points

    if mode in ("trace", "trace-norefine"):
        paths = [np.concatenate(t.paths) for t in _traced_real(model, traces, style, mode == "trace")]
    else:
        x, affs = real_inputs(traces, mode)
        paths = [map_points(A, p) for A, p in zip(affs, _predict(model, x, style))]
    return _resampled(paths, n_points), _resampled(traces.paths, n_points)


def _real_trace_paths(
    model: Any, traces: Traces, style: str | None, n_points: int = 301
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_real_paths` of the modes ``trace-norefine`` and ``trace`` and the traced paths
    from one pass of the product (refinement starts from the network's paths):
    (N, n_points, 2) each."""
    traced = _traced_real(model, traces, style, True)
    before = _resampled([np.concatenate(t.network_paths) for t in traced], n_points)
    after = _resampled([np.concatenate(t.paths) for t in traced], n_points)
    return before, after, _resampled(traces.paths, n_points)


# --------------------------------------------------------------------------------------------
# Figure and text
# --------------------------------------------------------------------------------------------


def draw_examples(
    model: HandwritingModel,
    path: Path | str,
    *,
    variants: Sequence[str] = VARIANTS,
    seed: int = DEFAULT_EVAL_SEED,
    real: Path | str | None = None,
    real_mode: str = "preprocess",
    style: str | None = None,
) -> Path:
    """Draw one example of each digit per test set, like the paper's Figure 3.

    Each panel: the input image in grey, the true path in blue and the predicted path in red
    (network pixels; real digits in MNIST pixels), the paper's DTW measure above it. Written
    atomically as PNG. ``style`` as in :func:`evaluate_model` (None: each row's own default).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from handwriting.datasets import make_dataset

    path = Path(path)
    rows: list[tuple[str, np.ndarray, np.ndarray, np.ndarray]] = []
    for v in variants:
        ds = make_dataset(v, per_digit=1, seed=seed)
        order = np.argsort(ds.labels, kind="stable")
        imgs = np.asarray(ds.images, dtype=np.float32)[order]
        st = set_style(model, real=False, variant=v) if style is None else style
        rows.append((v, imgs, np.asarray(ds.trajectories, dtype=np.float64)[order], _predict(model, imgs, st)))
    if real is not None:
        traces = load_traces(real)
        pick = [int(np.flatnonzero(traces.labels == d)[0]) for d in range(10) if np.any(traces.labels == d)]
        sub = Traces(traces.images[pick], traces.labels[pick], [traces.paths[i] for i in pick])
        pred, truth = _real_paths(model, sub, real_mode, set_style(model, real=True) if style is None else style)
        rows.append((real_set_name(real_mode), sub.images.astype(np.float32) / 255.0, truth, pred))
    ncol = max(len(r[1]) for r in rows)
    fig, axes = plt.subplots(len(rows), ncol, figsize=(1.25 * ncol, 1.35 * len(rows)), squeeze=False)
    for r, (name, imgs, truth, pred) in enumerate(rows):
        for c in range(ncol):
            ax = axes[r, c]
            ax.set_xticks([])
            ax.set_yticks([])
            if c >= len(imgs):
                ax.axis("off")
                continue
            size = imgs[c].shape[0]
            ax.imshow(np.clip(imgs[c], 0, 1), cmap="gray", vmin=0, vmax=1, extent=(0, size, size, 0))
            ax.plot(truth[c][:, 0], truth[c][:, 1], color="tab:blue", lw=1.2)
            ax.plot(pred[c][:, 0], pred[c][:, 1], color="tab:red", lw=1.2)
            d = float(paper_measure(pred[c], truth[c]))  # (the real row's paths are resampled already)
            ax.set_title(f"{d:.2f} px", fontsize=7, pad=2)
            if c == 0:
                ax.set_ylabel(name, fontsize=8)
    fig.suptitle("blue: true path, red: predicted (paper's DTW measure above each)", fontsize=8)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    try:
        atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=110))
    finally:
        plt.close(fig)
    return path


def format_table(results: dict[str, SetResult], *, label: str = "this model") -> str:
    """A plain-text table: our mean +- std beside the paper's three models, one row per set."""
    cols = [label] + list(PAPER_TABLE1)
    head = f"{'test set':<14}" + "".join(f"{c:>22}" for c in cols)
    lines = [head, "-" * len(head)]
    for name, r in results.items():
        cells = [f"{r.mean:.3f} +- {r.std:.3f}"]
        for row in PAPER_TABLE1.values():
            cells.append(f"{row[name][0]:.2f} +- {row[name][1]:.2f}" if name in row else "")
        note = (
            f"n = {r.n}"
            + (f", style {r.style}" if r.style is not None else "")
            + (f", {r.mode}" if r.mode is not None else "")
            + (", refined" if r.refined else "")
        )
        lines.append(f"{name:<14}" + "".join(f"{c:>22}" for c in cells) + f"   ({note})")
    return "\n".join(lines)


def results_json(results: dict[str, SetResult]) -> dict:
    """The ``handwrite evaluate --json`` object: ``{set: {"mean", "std", "n", "style", "per_digit", "paper"}}``
    (real handwriting rows also ``"mode"``, no ``"paper"``)."""
    return {name: r.to_dict() for name, r in results.items()}
