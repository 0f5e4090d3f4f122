"""2 x 3 affine maps of pixel coordinates (the Conventions of CONTRACT.md).

x = column (right), y = row (down), origin at the top-left corner; pixel (row r, col c) has its
centre at (c + 0.5, r + 0.5). A 2 x 3 matrix ``A`` maps ``p`` to ``A[:, :2] @ p + A[:, 2]``:
e.g. :func:`handwriting.preprocess`'s transform, network pixel -> input image pixel.
"""

from __future__ import annotations

import numpy as np

__all__ = ["to_homogeneous", "invert_affine", "map_points"]


def to_homogeneous(A: np.ndarray) -> np.ndarray:
    """2 x 3 affine -> 3 x 3 homogeneous matrix."""
    return np.vstack([np.asarray(A, dtype=np.float64).reshape(2, 3), [0.0, 0.0, 1.0]])


def invert_affine(A: np.ndarray) -> np.ndarray:
    """Inverse of a 2 x 3 affine map.

    Parameters
    ----------
    A : array_like, shape (2, 3)
        ``p -> A[:, :2] @ p + A[:, 2]``.

    Returns
    -------
    np.ndarray, shape (2, 3), float64
        The inverse map.
    """
    return np.linalg.inv(to_homogeneous(A))[:2]


def map_points(A: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply a 2 x 3 affine map to points.

    Parameters
    ----------
    A : array_like, shape (2, 3)
        The map, e.g. the transform returned by :func:`preprocess` (network pixel -> image
        pixel) or its :func:`invert_affine`.
    points : array_like, shape (..., 2)
        Points (x, y) in the map's source pixel coordinates.

    Returns
    -------
    np.ndarray, shape (..., 2), float64
        The mapped points.
    """
    A = np.asarray(A, dtype=np.float64).reshape(2, 3)
    p = np.asarray(points, dtype=np.float64)
    if p.shape[-1] != 2:
        raise ValueError(f"points must have shape (..., 2), got {p.shape}")
    return p @ A[:, :2].T + A[:, 2]
