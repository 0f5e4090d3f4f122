"""The worst real digits before and after shape refinement, as one figure.

``python -m handwriting.real_figure --real FILE.npz --out docs/figure-worst20.png [--model PATH]
[--n 20]``: every traced digit through :func:`handwriting.trace` without and with refinement
(the two ``handwrite evaluate --real`` rows), the ``n`` digits with the largest error *without*
refinement drawn in a grid: the MNIST image in grey, the traced pen path in blue (its start a
blue dot, an arrow for its direction), the path without refinement in orange (dashed), the
refined path in red (start and direction likewise), the paper's DTW measure before -> after above each panel. It prints the mean of both
rows over the set and over the ``n`` digits, and as a diagnostic the same with the direction
left free (the smaller of the path's and its reverse's measure) and the mean start distance.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["worst_paths", "draw_worst"]


def worst_paths(model: Any, real: Path, n: int = 20, style: str | None = None) -> dict[str, Any]:
    """The traced set's paths without and with refinement (MNIST px, arc-length resampled to
    301 points), their DTW measures, and the indices of the ``n`` worst without refinement."""
    from handwriting.evaluate import _real_trace_paths, load_traces, paper_measure, set_style

    traces = load_traces(real)
    style = set_style(model, real=True) if style is None else style
    before, after, truth = _real_trace_paths(model, traces, style)
    d0, d1 = paper_measure(before, truth), paper_measure(after, truth)
    worst = np.argsort(-d0, kind="stable")[:n]
    return {
        "images": traces.images,
        "labels": traces.labels,
        "truth": truth,
        "before": before,
        "after": after,
        "d_before": d0,
        "d_after": d1,
        "worst": worst,
    }


def draw_worst(data: dict[str, Any], out: Path, cols: int = 5) -> Path:
    """Draw :func:`worst_paths`'s worst digits (PNG, written atomically)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from common.files import atomic_write

    idx = data["worst"]
    rows = int(np.ceil(len(idx) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(2.0 * cols, 2.15 * rows), squeeze=False)
    for ax in axes.flat:
        ax.axis("off")
    for ax, i in zip(axes.flat, idx):
        ax.imshow(data["images"][i], cmap="gray", vmin=0, vmax=255, extent=(0, 28, 28, 0))
        for key, colour, style in (
            ("truth", "tab:blue", "-"),
            ("before", "tab:orange", "--"),
            ("after", "tab:red", "-"),
        ):
            p = data[key][i]
            ax.plot(p[:, 0], p[:, 1], style, color=colour, lw=1.1)
            if key != "before":  # which way the pen runs: an arrow a fifth of the way along
                k = len(p) // 5
                ax.annotate("", xy=p[k + 6], xytext=p[k], arrowprops={"arrowstyle": "-|>", "color": colour, "lw": 1.0})
        ax.plot(*data["truth"][i][0], "o", color="tab:blue", ms=3)
        ax.plot(*data["after"][i][0], "o", color="tab:red", ms=3)
        ax.set_title(
            f"{data['labels'][i]}: {data['d_before'][i]:.2f} -> {data['d_after'][i]:.2f} px", fontsize=8, pad=2
        )
        ax.axis("on")
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle(
        "the worst real digits without refinement: blue traced, orange dashed before, red refined "
        "(dots: starts, arrows: direction; DTW before -> after)",
        fontsize=8,
    )
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    try:
        atomic_write(Path(out), lambda f: fig.savefig(f, format="png", dpi=100))
    finally:
        plt.close(fig)
    return Path(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m handwriting.real_figure", description=__doc__.splitlines()[0])
    ap.add_argument("--real", type=Path, required=True, help="traced-digit file (.npz)")
    ap.add_argument("--out", type=Path, required=True, help="PNG to write")
    ap.add_argument("--model", type=Path, default=None)
    ap.add_argument("--n", type=int, default=20)
    args = ap.parse_args(argv)
    import handwriting

    model = handwriting.load_model(args.model) if args.model is not None else handwriting.load_model()
    data = worst_paths(model, args.real, args.n)
    draw_worst(data, args.out)
    w = data["worst"]
    print(
        f"all {len(data['d_before'])}: {data['d_before'].mean():.3f} -> {data['d_after'].mean():.3f} px; "
        f"the worst {len(w)}: {data['d_before'][w].mean():.3f} -> {data['d_after'][w].mean():.3f} px; figure {args.out}"
    )
    from handwriting.evaluate import paper_measure

    # a diagnostic, not a measure of the product: how much of the error is the pen's direction
    for key in ("before", "after"):
        rev = paper_measure(data[key][:, ::-1], data["truth"])
        free = np.minimum(data["d_" + key], rev)
        per = " / ".join(f"{free[data['labels'] == k].mean():.2f}" for k in np.unique(data["labels"]))
        start = np.linalg.norm(data[key][:, 0] - data["truth"][:, 0], axis=1).mean()
        print(
            f"{key}: direction left free {free.mean():.3f} px (per digit {per}); closer reversed "
            f"{100 * float((rev < data['d_' + key]).mean()):.1f} %; start {start:.2f} px from the traced start"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
