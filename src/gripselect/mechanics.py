"""Does the grasp hold?  Patch contacts with friction against gravity and handling loads.

Model (documented in docs/mechanics.md):

- Each pad meets its face over a *patch* (pad ∩ face), pressed with normal force F
  (the gripper's force) and friction coefficient μ.  With uniform pressure a patch
  resists a tangential force up to μF and a torque about its normal up to μF·ρ, where
  ρ = (1/A)∫|r - r₀| dA is the patch's mean distance from its centroid (for a line
  contact of length L, ρ = L/4).
- A patch's limit surface (the set of tangential force f and torsion τ it can hold) is
  taken as the ellipse (f/μF)² + (τ/μFρ)² ≤ 1 (Howe & Cutkosky's ellipsoidal
  approximation); the two patches together hold the Minkowski sum of their two
  ellipses, whose support function is the sum of theirs.  A load (f, τ) holds with
  safety factor λ = min over directions θ of (h₁(θ) + h₂(θ)) / (f cos θ + τ sin θ),
  h(θ) = μF √(cos²θ + ρ² sin²θ); λ ≥ 1 holds.  For a grasp at the centroid (τ = 0)
  this is 2μF ≥ f, the classical result.
- The load is the part's weight plus a handling acceleration ``a`` (0.5 g by default)
  in the worst direction: f_load = m(g + a·u), |u| = 1, u chosen to minimise λ.  The
  component along the closing axis pushes into a pad and is held by its normal force;
  the tangential part and the torque about the closing axis (lever from the patches'
  centre to the centre of mass) go to the limit surface.
- The force needed is F/λ (capacities scale with F).

A wrench-space metric for comparison with the literature is also computed: the
Ferrari–Canny ε (L1) of the contact set made of each patch's corners (those of its
minimum rotated rectangle), each a friction cone linearised to 8 edges, each patch
carrying unit normal force.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .geometry import unit

__all__ = ["Holding", "patch_radius", "holding", "ferrari_canny", "G", "limit_surface_factor"]

G = 9.80665  # m/s²


@dataclass(frozen=True)
class Holding:
    """How well a grasp holds.

    safety : λ, the factor by which the worst load could grow before slipping (≥ 1 holds).
    force_needed : per-pad normal force that just holds the worst load (N).
    force : per-pad normal force assumed (N).
    mass : part mass (kg).  load : the worst load's tangential force (N) and torsion (N·m).
    rho : the two patches' mean radii (mm).
    worst : the worst extra-acceleration direction u in the part frame (3,).
    epsilon : Ferrari–Canny ε (None unless asked).
    """

    safety: float
    force_needed: float
    force: float
    mass: float
    tangential: float
    torsion: float
    rho: tuple[float, float]
    worst: np.ndarray
    epsilon: float | None = None

    @property
    def holds(self) -> bool:
        return self.safety >= 1.0

    @property
    def margin(self) -> float:
        """λ - 1: the fraction of extra load the grasp could still take."""
        return self.safety - 1.0

    def to_dict(self) -> dict:
        out = {
            "holds": self.holds,
            "safety_factor": _r(self.safety),
            "force_needed_N": _r(self.force_needed),
            "force_N": _r(self.force),
            "mass_kg": _r(self.mass),
            "worst_tangential_N": _r(self.tangential),
            "worst_torsion_Nm": _r(self.torsion),
            "patch_radius_mm": [_r(x) for x in self.rho],
        }
        if self.epsilon is not None:
            out["ferrari_canny_epsilon"] = _r(self.epsilon)
        return out


def _r(x):
    x = float(x)
    return round(x, 6) if math.isfinite(x) else None


def patch_radius(patch) -> float:
    """ρ = (1/A)∫|r - centroid| dA of a shapely polygon (mm), in closed form.

    Each edge (a, b) of each ring, oriented so that the area lies to its left, spans a
    triangle with the centroid c whose integral of |r − c| is, with h the signed
    distance from c to the edge's line and t the position along it from the foot of
    the perpendicular, (|h|/6)(|b|t_b − |a|t_a) + (|h|³/6)(asinh(t_b/|h|) − asinh(t_a/|h|))
    (polar coordinates about c: R(φ) = |h|/cos φ, ∫R³/3 dφ); the signed sum over the
    edges is the integral over the polygon, holes and pieces included."""
    import shapely

    if patch is None or patch.is_empty or patch.area <= 0:
        return 0.0
    c = np.array([patch.centroid.x, patch.centroid.y])
    oriented = shapely.orient_polygons(patch)  # exteriors counter-clockwise, holes clockwise
    rings = shapely.get_rings(shapely.get_parts(oriented))
    coords, ring = shapely.get_coordinates(rings, return_index=True)
    xy = coords - c
    same = ring[1:] == ring[:-1]  # consecutive points of one ring: an edge
    a, b = xy[:-1][same], xy[1:][same]
    e = b - a
    length = np.hypot(e[:, 0], e[:, 1])
    keep = length > 0
    a, b, e, length = a[keep], b[keep], e[keep], length[keep]
    h = (a[:, 0] * e[:, 1] - a[:, 1] * e[:, 0]) / length  # > 0: c to the left of the edge
    t = e / length[:, None]
    ta, tb = np.einsum("ij,ij->i", a, t), np.einsum("ij,ij->i", b, t)
    ra, rb = np.hypot(a[:, 0], a[:, 1]), np.hypot(b[:, 0], b[:, 1])
    d = np.abs(h)
    live = d > 1e-12 * (ra + rb)  # an edge on a line through c spans no area
    d, ta, tb, ra, rb, sgn = d[live], ta[live], tb[live], ra[live], rb[live], np.sign(h[live])
    term = d / 6 * (rb * tb - ra * ta) + d**3 / 6 * (np.arcsinh(tb / d) - np.arcsinh(ta / d))
    return float(np.sum(sgn * term)) / float(patch.area)


_THETA = np.linspace(0.0, 2 * math.pi, 721)[:-1]
#: the samples searched: the first quadrant's, 0° to 90° (see limit_surface_factor)
_QUADRANT = _THETA[:181]
_COS, _SIN = np.cos(_QUADRANT), np.sin(_QUADRANT)


def limit_surface_factor(f: float, tau: float, caps: list[tuple[float, float]]) -> float:
    """λ for a load of tangential force ``f`` (N) and torsion ``tau`` (N·mm) against
    patches with (force capacity N, torsion capacity N·mm) each.

    λ = min over θ of Σ hᵢ(θ) / (f cos θ + |τ| sin θ): sampled every 0.5°, then refined
    around the best sample (relative error below 1e-6).  Only 0° to 90° is sampled: hᵢ
    depends on cos² θ and sin² θ alone, and with f, |τ| ≥ 0 the load is largest in the
    first quadrant, so every other sample's mirror there (π − θ, θ − π, 2π − θ, all
    samples) has a ratio as low or lower."""
    if f <= 0 and tau <= 0:
        return math.inf
    f, tau = abs(f), abs(tau)  # λ depends on neither sign (θ → π − θ, θ → −θ)

    def ratio(theta):
        c, s = np.cos(theta), np.sin(theta)
        h = np.zeros_like(theta)
        for fmax, mmax in caps:
            h += np.sqrt((fmax * c) ** 2 + (mmax * s) ** 2)
        load = f * c + tau * s
        out = np.full_like(theta, np.inf)
        ok = load > 1e-15 * (f + tau)
        out[ok] = h[ok] / load[ok]
        return out

    coarse = ratio(_QUADRANT)
    k = int(np.argmin(coarse))
    step = _THETA[1] - _THETA[0]
    fine = ratio(np.linspace(_THETA[k] - step, _THETA[k] + step, 401))
    return float(min(coarse[k], fine.min()))


def _sphere(n: int = 256) -> np.ndarray:
    """n Fibonacci directions on the unit sphere, deterministic."""
    i = np.arange(n) + 0.5
    phi = np.arccos(1 - 2 * i / n)
    theta = math.pi * (1 + 5**0.5) * i
    return np.column_stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)])


_DIRS = _sphere(96)


def holding(
    patches: tuple,
    contact2part: np.ndarray,
    centroid: np.ndarray,
    mass: float,
    *,
    friction: float,
    force: float,
    up: np.ndarray | None,
    acceleration: float = 0.5 * G,
    line_contact: bool = False,
) -> Holding:
    """Holding of a grasp whose two patches (shapely, contact (x, z) mm) are pressed
    with ``force`` N each.

    contact2part : the candidate's contact frame (y = closing axis).
    up : the table normal in the part frame (gravity = -up); None = gravity in the
        worst direction as well.
    """
    c2p = np.asarray(contact2part, dtype=float)
    rho = tuple(patch_radius(p) for p in patches)
    areas = [p.area if p is not None else 0.0 for p in patches]
    if min(areas) <= 0:
        return Holding(0.0, math.inf, force, mass, math.inf, math.inf, rho, np.zeros(3))
    # the patches' common centre (capacity-weighted: equal forces → the mean)
    cx = np.mean([p.centroid.x for p in patches])
    cz = np.mean([p.centroid.y for p in patches])
    rot = c2p[:3, :3]
    com = rot.T @ (np.asarray(centroid) - c2p[:3, 3])  # contact coordinates
    lever = com - np.array([cx, 0.0, cz])  # mm
    caps = [(friction * force, friction * force * r) for r in rho]
    if up is not None:
        # u sampled in contact coordinates (the sphere is isotropic)
        gravity = -G * (rot.T @ unit(up))
        dirs = np.vstack([_DIRS, gravity / G])  # the handling load along gravity is the usual worst
        loads = mass * (gravity[None, :] + acceleration * dirs)
    else:
        # gravity and handling in the worst directions: |g + a| along the worst u
        # the in-plane directions explicitly: the worst load lies in the contact plane
        dirs = np.vstack([_DIRS, [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]])
        loads = mass * (G + acceleration) * dirs
    tangential = np.hypot(loads[:, 0], loads[:, 2])
    torsion = lever[2] * loads[:, 0] - lever[0] * loads[:, 2]  # (lever × f)·y, N·mm
    # coarse λ for every load at once, then the exact value for the worst one
    h = np.zeros_like(_QUADRANT)  # (first quadrant only: see limit_surface_factor)
    for fmax, mmax in caps:
        h += np.sqrt((fmax * _COS) ** 2 + (mmax * _SIN) ** 2)
    load = tangential[:, None] * _COS[None, :] + np.abs(torsion)[:, None] * _SIN[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(load > 1e-12, h[None, :] / load, np.inf)
    coarse = ratio.min(axis=1)
    order = np.argsort(coarse)[:3]
    best, worst = math.inf, int(order[0])
    for k in order:
        lam = limit_surface_factor(float(tangential[k]), float(torsion[k]), caps)
        if lam < best:
            best, worst = lam, int(k)
    worst_u = rot @ dirs[worst]  # in the part frame
    return Holding(
        safety=float(best),
        force_needed=float(force / best) if best > 0 else math.inf,
        force=force,
        mass=mass,
        tangential=float(tangential[worst]),
        torsion=float(torsion[worst]) / 1000.0,
        rho=rho,
        worst=worst_u,
    )


def ferrari_canny(patches: tuple, contact2part: np.ndarray, width: float, centroid: np.ndarray, friction: float, scale: float,
                  edges: int = 8) -> float:
    """Ferrari–Canny ε (L1) of the grasp: patch corners as point contacts, each with a
    friction cone of ``edges`` edges; torques divided by ``scale`` (mm, e.g. the part's
    largest distance from its centroid).  0 when the grasp is not force-closure."""
    from scipy.spatial import ConvexHull, QhullError

    c2p = np.asarray(contact2part, dtype=float)
    rot, origin = c2p[:3, :3], c2p[:3, 3]
    wrenches = []
    for side, patch in enumerate(patches):
        if patch is None or patch.is_empty:
            return 0.0
        # the patch's corners: those of its minimum rotated rectangle (4 points), so
        # that the 6-D hull stays small (2 patches × 4 corners × cone edges)
        rect = patch.minimum_rotated_rectangle
        corners = np.asarray(rect.exterior.coords)[:-1] if rect.geom_type == "Polygon" else np.asarray(rect.coords)
        sign = 1.0 if side == 0 else -1.0  # face 0 lies at +width/2; its pad pushes along -y
        normal_c = np.array([0.0, -sign, 0.0])
        for x, z in corners:
            p = np.array([x, sign * width / 2, z])
            weight = 1.0 / len(corners)
            for k in range(edges):
                t = 2 * math.pi * k / edges
                tang = np.array([math.cos(t), 0.0, math.sin(t)])
                f_c = weight * (normal_c + friction * tang)
                f = rot @ f_c
                pp = rot @ p + origin
                tau = np.cross(pp - centroid, f) / scale
                wrenches.append(np.concatenate([f, tau]))
    w = np.asarray(wrenches)
    try:
        hull = ConvexHull(w)
    except (QhullError, ValueError):
        return 0.0
    # facets: normal·x + offset ≤ 0 inside; distance of the origin = -offset
    dist = -hull.equations[:, -1]
    eps = float(dist.min())
    return max(0.0, eps)
