"""What a smaller work image for small inputs would change (issue 13's image-to-path goal).

    python bench/upsample.py [--digits 300] [--min-work 84]

Traces the first ``--digits`` MNIST test digits (28 x 28, without refinement, the shipped
model) as the tree does (``handwriting.image_files._MIN_WORK`` 160: 6x upsampling) and with a
smaller work image (``--min-work``, default 84: 3x), and prints the CPU time of each per digit
and how far the traced paths move: the change the issue's constraints rule out ("the same DTW
figures"). The tree is not changed: the setting is swapped for the run only.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import handwriting  # noqa: E402
import handwriting.image_files as image_files  # noqa: E402
from handwriting.mnist import read_idx  # noqa: E402


def _traced(images: np.ndarray, model, min_work: int) -> tuple[list[np.ndarray], float]:
    """Each image's traced path (its digits' strokes joined) and the CPU ms a digit."""
    before, image_files._MIN_WORK = image_files._MIN_WORK, min_work
    try:
        t0 = time.process_time()
        paths = [np.concatenate(handwriting.trace(im, refine=False, model=model)) for im in images]
        return paths, 1000 * (time.process_time() - t0) / len(images)
    finally:
        image_files._MIN_WORK = before


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--digits", type=int, default=300)
    ap.add_argument("--min-work", type=int, default=84)
    ap.add_argument("--mnist", default=str(REPO.parent / "shared" / "data" / "mnist"))
    args = ap.parse_args(argv)
    images = read_idx(Path(args.mnist) / "t10k-images-idx3-ubyte.gz")[: args.digits]
    model = handwriting.load_model()
    now, t_now = _traced(images, model, image_files._MIN_WORK)
    small, t_small = _traced(images, model, args.min_work)
    pairs = [(a, b) for a, b in zip(now, small) if a.shape == b.shape]
    moves = [np.linalg.norm(a - b, axis=1) for a, b in pairs]
    print(
        f"{len(images)} MNIST test digits, traced without refinement: work image {image_files._MIN_WORK} px "
        f"{t_now:.2f} ms CPU a digit, {args.min_work} px {t_small:.2f} ms ({t_small / t_now:.2f}x)"
    )
    print(
        f"paths moved {np.mean([m.mean() for m in moves]):.3f} px on average; each path's largest move median "
        f"{np.median([m.max() for m in moves]):.3f} px, max {max(m.max() for m in moves):.2f} px; "
        f"{len(pairs)}/{len(images)} with the same point count"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
