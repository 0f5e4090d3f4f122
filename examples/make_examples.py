"""Make the example input images in this folder (deterministic; NumPy, OpenCV and Pillow only).

Each example is a digit a person might make: written with a pen on paper and photographed,
chalked on a board, drawn on a tablet. The strokes are hand-made (control points picked by
hand, joined by a Catmull-Rom spline), not the package's synthetic digits.

    python examples/make_examples.py          # rewrites the files next to this script

``examples()`` returns ``{file name: (image array as stored, pen path (N, 2) in its pixels)}``
for the tests.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import cv2
import numpy as np
from PIL import Image

HERE = Path(__file__).resolve().parent


def catmull_rom(points: np.ndarray, per_segment: int = 24) -> np.ndarray:
    """A smooth curve (M, 2) through the control points (K, 2) (ends repeated)."""
    p = np.asarray(points, dtype=np.float64)
    q = np.vstack([p[:1], p, p[-1:]])
    t = np.linspace(0.0, 1.0, per_segment, endpoint=False)[:, None]
    out = []
    for i in range(1, len(q) - 2):
        p0, p1, p2, p3 = q[i - 1], q[i], q[i + 1], q[i + 2]
        out.append(0.5 * ((2 * p1) + (-p0 + p2) * t + (2 * p0 - 5 * p1 + 4 * p2 - p3) * t**2
                          + (-p0 + 3 * p1 - 3 * p2 + p3) * t**3))
    out.append(p[-1:])
    return np.vstack(out)


def rotate(path: np.ndarray, deg: float, centre: tuple[float, float]) -> np.ndarray:
    th = np.deg2rad(deg)
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    c = np.asarray(centre)
    return (path - c) @ R.T + c


def stroke(shape: tuple[int, int], path: np.ndarray, width: float) -> np.ndarray:
    """Ink coverage in [0, 1] of a round pen of ``width`` px along ``path`` (pixel centres at
    c + 0.5), anti-aliased by 4x supersampling."""
    h, w = shape
    k = 4
    canvas = np.zeros((h * k, w * k), np.uint8)
    pts = np.round((path * k - 0.5) * 16).astype(np.int32).reshape(-1, 1, 2)
    cv2.polylines(canvas, [pts], False, 255, thickness=int(round(width * k)), lineType=cv2.LINE_AA, shift=4)
    return cv2.resize(canvas, (w, h), interpolation=cv2.INTER_AREA).astype(np.float32) / 255.0


# Hand-picked control points (x, y in pixels of a 400 x 400 page).
THREE = [(130, 120), (165, 88), (215, 80), (262, 100), (272, 145), (245, 185), (200, 200),
         (250, 212), (282, 255), (275, 305), (232, 332), (178, 330), (128, 300)]
SEVEN = [(120, 110), (200, 104), (300, 100), (262, 170), (222, 245), (195, 320)]
TWO = [(105, 125), (135, 90), (185, 78), (228, 100), (235, 150), (200, 205), (150, 255),
       (100, 300), (170, 296), (245, 298)]


def digit3() -> tuple[np.ndarray, np.ndarray]:
    """A '3' in dark ink on slightly textured, unevenly lit paper: 8-bit grey PNG, 400 x 400."""
    rng = np.random.default_rng(3)
    path = rotate(catmull_rom(THREE), 4.0, (200, 200))
    ink = stroke((400, 400), path, 11)
    yy, xx = np.mgrid[0:400, 0:400] / 400.0
    texture = cv2.GaussianBlur(rng.normal(0, 1, (400, 400)).astype(np.float32), (0, 0), 6) * 0.06
    paper = 0.93 - 0.06 * xx - 0.04 * yy + texture
    img = paper * (1 - 0.78 * ink)
    return np.clip(np.round(img * 255 / 3) * 3, 0, 255).astype(np.uint8), path


def digit7() -> tuple[np.ndarray, np.ndarray]:
    """A '7' chalked on a dark green board (light on dark): RGB JPEG, 480 x 360."""
    rng = np.random.default_rng(7)
    path = catmull_rom(SEVEN) * 0.9 + np.array([40.0, -10.0])
    ink = stroke((360, 480), path, 14)
    grain = rng.uniform(0.55, 1.0, (360, 480)).astype(np.float32)
    ink = ink * cv2.GaussianBlur(grain, (0, 0), 0.7)
    board = np.array([40, 70, 52], np.float32) / 255.0
    chalk = np.array([235, 238, 230], np.float32) / 255.0
    img = board * (1 - ink[..., None]) + chalk * ink[..., None]
    return (np.clip(img, 0, 1) * 255).astype(np.uint8), path


def digit2() -> tuple[np.ndarray, np.ndarray]:
    """A '2' drawn in blue on a transparent tablet canvas: RGBA PNG, 320 x 320."""
    path = catmull_rom(TWO) * 0.8
    ink = stroke((320, 320), path, 6)
    img = np.zeros((320, 320, 4), np.uint8)
    img[..., :3] = (30, 60, 200)
    img[..., 3] = np.round(ink * 255).astype(np.uint8)
    return img, path


def examples() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    return {"digit3.png": digit3(), "digit7.jpg": digit7(), "digit2.png": digit2()}


def main(out: Path = HERE) -> int:
    for name, (img, _) in examples().items():
        target = out / name
        tmp = target.with_name(f".{target.stem}.tmp{target.suffix}")
        kw = {"quality": 80} if name.endswith(".jpg") else {"optimize": True}
        Image.fromarray(img).save(tmp, **kw)
        os.replace(tmp, target)
        print(f"wrote {target} ({target.stat().st_size / 1024:.1f} KiB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
