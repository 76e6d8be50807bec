"""Small geometric helpers shared by every stage: frames, bases, labels.

Frames are 4×4 homogeneous matrices named ``a2b`` (they map coordinates in frame *a*
to coordinates in frame *b*).  Compose them with :func:`compose` only.
"""

from __future__ import annotations

import math
from typing import Iterable

import numpy as np

__all__ = [
    "readonly",
    "unit",
    "compose",
    "invert",
    "frame",
    "transform_points",
    "transform_vectors",
    "plane_basis",
    "rotation_between",
    "quaternion_xyzw",
    "pose_dict",
    "axis_label",
    "polygon_area_normal",
    "AXES",
]

AXES = {
    "x": np.array([1.0, 0.0, 0.0]),
    "y": np.array([0.0, 1.0, 0.0]),
    "z": np.array([0.0, 0.0, 1.0]),
}


def readonly(array: np.ndarray) -> np.ndarray:
    """Return ``array`` as a float or int ndarray that cannot be written to."""
    out = np.array(array, copy=True)
    out.flags.writeable = False
    return out


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b of two 3-vectors: np.cross's arithmetic, without its broadcasting set-up
    (a tenth of the time on one pair; a frame is built per candidate)."""
    a0, a1, a2 = (float(x) for x in a)
    b0, b1, b2 = (float(x) for x in b)
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def unit(vector: Iterable[float]) -> np.ndarray:
    """The unit vector along ``vector`` (3,).  Raises ValueError on a zero vector."""
    v = np.asarray(vector, dtype=float)
    # what np.linalg.norm computes for a real vector, without its dispatch
    n = math.sqrt(float(v @ v)) if v.ndim == 1 else float(np.linalg.norm(v))
    if not math.isfinite(n) or n == 0.0:
        raise ValueError(f"cannot normalise {v.tolist()}")
    return v / n


def compose(*frames: np.ndarray) -> np.ndarray:
    """``compose(b2c, a2b) = a2c``: the product of 4×4 frames, left to right."""
    out = np.eye(4)
    for f in frames:
        out = out @ np.asarray(f, dtype=float)
    return out


def invert(a2b: np.ndarray) -> np.ndarray:
    """The inverse of a rigid 4×4 frame (b2a)."""
    a2b = np.asarray(a2b, dtype=float)
    rot = a2b[:3, :3]
    out = np.eye(4)
    out[:3, :3] = rot.T
    out[:3, 3] = -rot.T @ a2b[:3, 3]
    return out


def frame(origin, x=None, y=None, z=None) -> np.ndarray:
    """A right-handed 4×4 frame with the given origin and at least two axes.

    The first given axis in the order z, y, x is kept exactly; the second is made
    orthogonal to it; the third is their cross product.
    """
    given = {k: None if a is None else unit(a) for k, a in (("x", x), ("y", y), ("z", z))}
    if sum(a is not None for a in given.values()) < 2:
        raise ValueError("frame needs at least two axes")
    gx, gy, gz = given["x"], given["y"], given["z"]
    if gz is not None and gy is not None:
        gy = unit(gy - gz * (gy @ gz))
        gx = cross3(gy, gz)
    elif gz is not None:
        gx = unit(gx - gz * (gx @ gz))
        gy = cross3(gz, gx)
    else:
        gx = unit(gx - gy * (gx @ gy))
        gz = cross3(gx, gy)
    out = np.eye(4)
    out[:3, 0], out[:3, 1], out[:3, 2] = gx, gy, gz
    out[:3, 3] = np.asarray(origin, dtype=float)
    return out


def transform_points(a2b: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Points (n, 3) in frame a → (n, 3) in frame b."""
    p = np.asarray(points, dtype=float)
    return p @ a2b[:3, :3].T + a2b[:3, 3]


def transform_vectors(a2b: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """Directions (n, 3) or (3,) in frame a → frame b (rotation only)."""
    return np.asarray(vectors, dtype=float) @ np.asarray(a2b)[:3, :3].T


def plane_basis(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A deterministic orthonormal basis (u, v) of the plane ⟂ ``normal``.

    (u, v, normal) is right-handed.  For a normal along a coordinate axis the basis is
    made of coordinate axes, so projected coordinates stay readable.
    """
    n = unit(normal)
    # the coordinate axis least aligned with n seeds u
    seed = AXES["xyz"[int(np.argmin(np.abs(n)))]]
    u = unit(seed - n * (seed @ n))
    v = cross3(n, u)
    return u, v


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The 3×3 rotation taking unit vector ``a`` onto unit vector ``b`` (smallest angle)."""
    a, b = unit(a), unit(b)
    c = float(a @ b)
    if c > 1.0 - 1e-12:
        return np.eye(3)
    if c < -1.0 + 1e-12:
        # half turn about any axis ⟂ a
        u, _ = plane_basis(a)
        return 2.0 * np.outer(u, u) - np.eye(3)
    axis = np.cross(a, b)
    s = float(np.linalg.norm(axis))
    k = axis / s
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * kx + (1 - c) * (kx @ kx)


def quaternion_xyzw(rotation: np.ndarray) -> np.ndarray:
    """The unit quaternion (x, y, z, w) of a 3×3 rotation (w ≥ 0)."""
    from scipy.spatial.transform import Rotation

    q = Rotation.from_matrix(np.asarray(rotation, dtype=float)[:3, :3]).as_quat()
    if q[3] < 0:
        q = -q
    return q


def pose_dict(a2b: np.ndarray, *, scale: float = 1.0, digits: int = 6) -> dict:
    """A frame as JSON: ``matrix`` (4×4), ``position`` and ``quaternion_xyzw``.

    ``scale`` multiplies the translation (1.0 for mm, 1e-3 for metres).
    """
    m = np.array(a2b, dtype=float)
    m[:3, 3] *= scale
    return {
        "matrix": [[round(float(x), digits) for x in row] for row in m],
        "position": [round(float(x), digits) for x in m[:3, 3]],
        "quaternion_xyzw": [round(float(x), digits) for x in quaternion_xyzw(m[:3, :3])],
    }


def axis_label(normal: np.ndarray, cos_tol: float) -> str:
    """The axial plane a plane with this normal is parallel to, or ``oblique``.

    A normal along x means the face is parallel to the y-z plane, and so on.
    """
    n = unit(normal)
    for k, label in ((0, "y-z"), (1, "z-x"), (2, "x-y")):
        if abs(n[k]) >= cos_tol:
            return label
    return "oblique"


def polygon_area_normal(points: np.ndarray) -> np.ndarray:
    """Newell's vector of a closed 3-D polygon (k, 3): direction = normal, length = area."""
    p = np.asarray(points, dtype=float)
    q = np.roll(p, -1, axis=0)
    return 0.5 * np.cross(p, q).sum(axis=0)
