"""Goodness indices: how good a practical candidate is, with the reasons.

``seed`` is the thesis' global score: 1 / (distance from the candidate's centre to the
part's centroid), the distance in inches as in the thesis, capped at 99.99.  It is the
same for grips and clamps.

``default`` (0…100) is the quality of the candidate's best pose: for a grip, the
holding margin from the mechanics, the pad contact, the distance from the centre of
mass and the table clearance (:func:`gripselect.poses.pose_quality`); for a clamp,
the clamp depth, the jaw contact and the centring (:func:`gripselect.poses.clamp_quality`).

``robust`` is ``default`` with the holding and contact terms taken as the 10th
percentile over seeded perturbations of the grasp (pad centre ±2 mm, angle ±2°, μ
±10 %, all 1-σ), so grasps that hold only when placed exactly rank lower.

See docs/scoring.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from .extract import Candidate
from .part import Part
from .tolerances import SCORE_DIGITS, significant

__all__ = ["Score", "seed_score", "pose_score", "robust_grip_score", "grip_bound", "clamp_bound", "SCORERS", "SEED_CAP", "score_key", "SCORE_DIGITS"]

SEED_CAP = 99.99


def score_key(value: float) -> float:
    """A score rounded for ranking: scores are compared at SCORE_DIGITS significant
    digits, ties going to the lower candidate id."""
    return significant(value, SCORE_DIGITS)

MM_PER_IN = 25.4


@dataclass(frozen=True)
class Score:
    """A goodness index (higher is better) and what it is made of."""

    value: float
    scorer: str
    breakdown: Mapping[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"value": round(self.value, 6), "scorer": self.scorer,
                "breakdown": {k: (round(v, 6) if isinstance(v, float) else v) for k, v in self.breakdown.items()}}


def seed_score(part: Part, candidate: Candidate) -> Score:
    """1 / distance(centre, centroid) in 1/in, capped at 99.99 (Connolly 1986, §3.3.2)."""
    d_mm = float(np.linalg.norm(np.asarray(candidate.center) - part.centroid))
    d_in = d_mm / MM_PER_IN
    value = SEED_CAP if d_in <= 1.0 / SEED_CAP else 1.0 / d_in
    return Score(value=value, scorer="seed", breakdown={"distance_mm": d_mm, "distance_in": d_in})


SCORERS = ("default", "seed", "robust")


def pose_score(evaluation, scorer: str) -> Score:
    """The default score of a grip or clamp evaluation: its best pose's quality."""
    if not evaluation.poses:
        why = "no feasible pose" if evaluation.failures else "no poses generated (--no-geometry)"
        return Score(value=0.0, scorer=scorer, breakdown={"reason": why})
    best = evaluation.poses[0]
    breakdown: dict = {"pose": 0, "quality": float(best.quality)}
    terms = best.details.get("quality_terms") if hasattr(best, "details") else None
    if terms is None:
        terms = getattr(best, "terms", {})
    breakdown.update({f"term_{k}": float(v) for k, v in terms.items()})
    hold = getattr(best, "holding", None)
    if hold is not None:
        breakdown["safety_factor"] = float(hold.safety)
        breakdown["force_needed_N"] = float(hold.force_needed)
    if hasattr(best, "contact"):
        breakdown["contact_fraction"] = float(min(best.contact))
        breakdown["offset_mm"] = float(best.offset)
    if hasattr(best, "depth"):
        breakdown["clamp_depth_mm"] = float(best.depth)
    return Score(value=float(best.quality), scorer=scorer, breakdown=breakdown)


#: perturbation of the robust scorer (1-σ): pad centre (mm), angle (deg), μ (relative)
ROBUST_NOISE = {"position_mm": 2.0, "angle_deg": 2.0, "friction": 0.10, "samples": 16, "percentile": 10, "seed": 7}


def robust_grip_score(part: Part, cand: Candidate, evaluation, gripper, load, noise=ROBUST_NOISE) -> Score:
    """The default score with holding and contact under seeded grasp noise."""
    import math

    from .geometry import invert
    from .mechanics import holding
    from .poses import pad_polygon, pose_quality

    base = pose_score(evaluation, "robust")
    if not evaluation.poses or load is None:
        return base
    pose = evaluation.poses[0]
    c2p = np.asarray(cand.contact2part)
    g2c = invert(c2p) @ np.asarray(pose.gripper2part)
    x2 = np.array([g2c[0, 0], g2c[2, 0]])
    z2 = np.array([g2c[0, 2], g2c[2, 2]])
    rng = np.random.default_rng(noise["seed"] * 100003 + cand.id)
    region_a, region_b = cand.face_regions
    pad_area = gripper.pad_width * gripper.pad_height
    lams, fracs = [], []
    for _ in range(noise["samples"]):
        dp = rng.normal(0.0, noise["position_mm"], 2)
        da = math.radians(rng.normal(0.0, noise["angle_deg"]))
        mu = gripper.friction * max(0.05, 1.0 + rng.normal(0.0, noise["friction"]))
        c, s_ = math.cos(da), math.sin(da)
        rot = np.array([[c, -s_], [s_, c]])
        pad = pad_polygon(np.asarray(pose.pad_center) + dp, rot @ x2, rot @ z2, gripper.pad_width, gripper.pad_height)
        pa, pb = pad.intersection(region_a), pad.intersection(region_b)
        fr = (pa.area / pad_area, pb.area / pad_area)
        fracs.append(min(fr))
        if min(fr) <= 0:
            lams.append(0.0)
            continue
        h = holding((pa, pb), c2p, part.centroid, load.mass, friction=mu, force=gripper.grip_force, up=load.up,
                    acceleration=load.acceleration)
        lams.append(h.safety)
    q = noise["percentile"]
    lam = float(np.percentile(lams, q))
    frac = float(np.percentile(fracs, q))

    class _H:
        safety = lam

    value, terms = pose_quality(part, gripper, _H, (frac, frac), pose.gripper2part[:3, 3], pose.clearance,
                                0.0 if pose.approach_world is None else float(-pose.approach_world[2]))
    breakdown = dict(base.breakdown)
    breakdown.update({"robust_safety_factor": lam, "robust_contact_fraction": frac,
                      "robust_samples": noise["samples"], "robust_percentile": q})
    breakdown.update({f"term_{k}": float(v) for k, v in terms.items()})
    return Score(value=float(value), scorer="robust", breakdown=breakdown)


def grip_bound(part: Part, cand: Candidate, gripper, load, scoring: str, *, placement=None, options=None,
               tolerances=None) -> float:
    """An upper bound on the score any pose of this grip can reach, cheap (no poses).

    Used to pose candidates best first (see gripselect.select.Ranking): a candidate is
    posed only when its bound could beat the best score found.  For ``seed`` the
    score itself (it does not depend on the pose).  For ``default`` each term of
    :func:`gripselect.poses.pose_quality` is bounded: holding by 2μF over the
    tangential part of the load along gravity (the limit surface can do no better
    than pure sliding; λ is a minimum over load directions that include that one);
    contact by :func:`contact_bound` (the regions a pad can touch, their area and
    width); centring by the distance from the centre of mass to the overlap (to the
    farther region, when coplanar faces join them), less the pad's half-diagonal (the
    pad centre may overhang by that much);
    clearance, with the part on the table (``placement``), by the height of the
    regions' highest point (a pad touches both regions, so its lowest point is no
    higher than theirs), else by its maximum; the from-above tie-break by its maximum.
    ``robust`` bounds holding by 1 (its friction is perturbed).
    ``options`` (GraspOptions) and ``tolerances``: the posing's, which decide the
    regions joined with coplanar faces and the pad's gap off the face.
    """
    import math

    from .geometry import invert
    from .mechanics import G
    from .poses import CLEARANCE_FULL, QUALITY_WEIGHTS, SAFETY_FULL

    if scoring == "seed":
        return seed_score(part, cand).value
    w = QUALITY_WEIGHTS
    regions = _pad_regions(part, cand, gripper, tolerances)
    c_ub = contact_bound(cand, gripper, regions)
    h_ub = 1.0
    c2p = np.asarray(cand.contact2part)
    touchable = all(r is not None and not r.is_empty for r in regions)
    cl_ub = 1.0
    if placement is not None and touchable:
        from .poses import GraspOptions

        gap = (options or GraspOptions()).contact_gap
        cl_ub = float(np.clip(_highest_touch(cand, np.asarray(placement.part2world) @ c2p, regions, gap)
                              / CLEARANCE_FULL, 0.0, 1.0))
    if load is not None and scoring != "robust":
        if load.up is not None:
            g_c = c2p[:3, :3].T @ (-np.asarray(load.up, dtype=float))
            tangential = load.mass * (G + load.acceleration) * math.sqrt(max(0.0, 1.0 - float(g_c[1]) ** 2))
        else:
            tangential = load.mass * (G + load.acceleration)
        if tangential > 1e-12:
            lam = 2 * gripper.friction * gripper.grip_force / tangential
            h_ub = float(np.clip((lam - 1) / (SAFETY_FULL - 1), 0, 1))
    com = (invert(c2p) @ np.append(part.centroid, 1.0))[:3]
    from shapely.geometry import Point

    at = Point(float(com[0]), float(com[2]))
    joined = any(r is not f for r, f in zip(regions, cand.face_regions))
    if joined and touchable:
        # joined with coplanar faces: the pads' common part may lie beyond the two faces'
        # overlap, but a pad touches both regions
        d_plane = max(float(r.distance(at)) for r in regions)
    else:
        d_plane = float(cand.overlap.distance(at)) if not cand.overlap.is_empty else 0.0
    half_diag = 0.5 * math.hypot(gripper.pad_width, gripper.pad_height)
    d = math.hypot(max(0.0, d_plane - half_diag), float(com[1]))
    cent_ub = 1.0 / (1.0 + d / max(part.radius, 1e-9))
    return 100 * (w["holding"] * h_ub + w["contact"] * c_ub + w["centring"] * cent_ub + w["clearance"] * cl_ub) + 0.1


#: slack added to the bounds' geometric terms, for the posing's patches rounded to the
#: 1e-6 mm grid (their areas and heights may exceed the exact ones by that much)
BOUND_SLACK = 1e-6


def _pad_regions(part: Part, cand: Candidate, gripper, tolerances) -> tuple:
    """The two regions a pad of this candidate can touch, as the posing sees them
    (:func:`gripselect.poses.pad_regions`, kept on the part, so the posing that follows
    reuses them)."""
    from .poses import pad_regions
    from .tolerances import DEFAULT_TOLERANCES

    if cand.face_regions[0] is None:
        return cand.face_regions
    return pad_regions(part, cand, gripper, tolerances or DEFAULT_TOLERANCES)[:2]


def contact_bound(cand: Candidate, gripper, regions) -> float:
    """An upper bound (0…1) on the contact term of any pose, the smaller pad's share
    of its face.  Per flat side, the share is at most the region's area over the
    pad's, and at most its width times the pad's diagonal over the pad's area (a pad
    meets a strip w wide, the region's narrowest enclosing rectangle, in chords no
    longer than its diagonal).  A line contact's share, the line under the pad over
    the pad's chord along it, is at most the line's length (its strip's area over
    LINE_WIDTH) over the pad's shorter side, the shortest such chord."""
    import math

    from .contacts import LINE_WIDTH
    from .poses import contact_width

    pad_area = gripper.pad_width * gripper.pad_height
    diag = math.hypot(gripper.pad_width, gripper.pad_height)
    lines = cand.meta.get("line", (False, False))
    c_ub = 1.0
    for region, line in zip(regions, lines):
        if region is None:
            continue
        if region.is_empty:
            return 0.0
        if line:
            c_ub = min(c_ub, float(region.area) / (LINE_WIDTH * min(gripper.pad_width, gripper.pad_height)))
            continue
        # (the short side of its narrowest enclosing rectangle, as small_contact measures a patch)
        c_ub = min(c_ub, float(region.area) / pad_area, contact_width(region, False) * diag / pad_area)
    return min(1.0, c_ub + BOUND_SLACK)


def _highest_touch(cand: Candidate, c2w: np.ndarray, regions, gap: float) -> float:
    """An upper bound (mm above the table) on the lowest point of the gripper in any
    pose of this candidate: a pad touches both regions, so some point of each pad lies
    over its region, at most ``gap`` off the face along the contact y axis; the pad's
    (and so the gripper's) lowest point is no higher than the lower of the two
    regions' highest points."""
    import shapely

    half = float(cand.width) / 2
    rz = c2w[2]
    tops = []
    for region, y in zip(regions, (half, -half)):
        pts = shapely.get_coordinates(region)
        if len(pts) == 0:
            return float("inf")
        tops.append(float((pts[:, 0] * rz[0] + pts[:, 1] * rz[2]).max()) + rz[1] * y + rz[3])
    return min(tops) + abs(float(rz[1])) * gap + BOUND_SLACK


def clamp_bound(part: Part, cand: Candidate, vise, scoring: str) -> float:
    """An upper bound on any clamp pose's score (see :func:`grip_bound`): depth and
    centring at their maxima, contact by the smaller face's area over the jaw area."""
    from .poses import CLAMP_WEIGHTS

    if scoring == "seed":
        return seed_score(part, cand).value
    c_ub = 1.0
    for region in cand.face_regions:
        if region is not None:
            c_ub = min(c_ub, float(region.area) / (vise.jaw_width * vise.grip_band))
    w = CLAMP_WEIGHTS
    return 100 * (w["depth"] + w["contact"] * c_ub + w["centring"])