"""Verify grasps in physics: a MuJoCo lift-and-shake test of selected grasps.

The thesis says the effectiveness of its selections "cannot be tested without trying
the grip configurations with a robot or a robot simulator".  This package is that
simulator check:

    >>> from gripselect import plan
    >>> from gripselect.sim import verify_plan
    >>> p = plan("part.step", gripper="robotiq-2f85", rest_on="auto")
    >>> [r.held for r in verify_plan(p, top=3)]                    # doctest: +SKIP
    [True, True, False]

Each test builds (once per part) a MuJoCo model of the part resting on the table and
of the gripper (:mod:`gripselect.sim.model`), then approaches, closes force-limited,
lifts, shakes along three axes and rotates about the closing axis, and reports whether
the part stayed in the hand, how far it slipped and turned, and why it failed
(:class:`VerifyResult`, :data:`REASONS`).  Results are deterministic: the same grasp
gives the same numbers on every run.

``import gripselect.sim`` is light: MuJoCo and CoACD load on the first test.
"""

from __future__ import annotations

import math
from collections import OrderedDict

import numpy as np

from ..errors import GripselectError, UsageError
from .result import DEFAULT_SETTINGS, REASONS, SimSettings, VerifyResult

__all__ = [
    "VerifyResult",
    "SimSettings",
    "DEFAULT_SETTINGS",
    "REASONS",
    "PlanFileError",
    "verify_plan",
    "verify_pose",
    "plan_grasps",
    "simulator",
    "default_placement",
    "analytic_force",
]


class PlanFileError(GripselectError):
    """A plan file given to ``gripselect verify`` cannot be used: missing, not JSON, not a
    gripselect plan, for another part, or without grasp poses."""


def require_sim() -> None:
    """Raises MissingExtraError ("install gripselect[sim] for verify") without MuJoCo or CoACD."""
    from ..extras import require

    require("mujoco", "sim", "verify")
    require("coacd", "sim", "verify")


_SIMS: OrderedDict = OrderedDict()
_SIMS_KEPT = 4


def simulator(part, gripper, part2world: np.ndarray, density: float, settings: SimSettings = DEFAULT_SETTINGS):
    """The compiled :class:`~gripselect.sim.model.GraspSim` for this part, gripper, pose on
    the table and density (the last few are kept, so repeated tests reuse the model)."""
    from .decompose import mesh_key
    from .model import GraspSim

    p2w = np.ascontiguousarray(part2world, dtype=float)
    key = (mesh_key(part.vertices, part.triangles, {}), gripper, p2w.tobytes(), float(density), settings)
    sim = _SIMS.get(key)
    if sim is None:
        sim = GraspSim(part, gripper, p2w, density, settings=settings)
        _SIMS[key] = sim
        while len(_SIMS) > _SIMS_KEPT:
            _SIMS.popitem(last=False)
    else:
        _SIMS.move_to_end(key)
    return sim


def default_placement(part):
    """The part on the table in its most probable stable pose (for plans made without
    ``--rest-on``)."""
    from ..world import place, stable_poses

    best = stable_poses(part)[0]
    return place(part, np.asarray(best.down), probability=best.probability)


def analytic_force(part, candidate, pose, gripper, density: float, up, acceleration: float,
                   friction: float | None = None) -> float | None:
    """The per-pad force (N) that just holds the part against gravity plus
    ``acceleration`` (m/s², worst direction) by :func:`gripselect.mechanics.holding`,
    with μ ``friction`` (default the gripper's), for a pose with contact patches;
    None without them."""
    from ..constraints import part_mass
    from ..mechanics import holding

    patches = getattr(pose, "patches", None)
    if not patches or any(p is None or p.is_empty for p in patches):
        return None
    mu = gripper.friction if friction is None else float(friction)
    h = holding(tuple(patches), candidate.contact2part, part.centroid, part_mass(part, density), friction=mu,
                force=gripper.grip_force, up=up, acceleration=acceleration)
    return float(h.force_needed) if math.isfinite(h.force_needed) else None


def plan_grasps(plan, top: int = 1) -> list[tuple[int, int]]:
    """(candidate id, pose index) of the grasps to test, best first: the selected grip
    and its pose, then the next best practical grips (their best pose), ``top`` in all."""
    from ..select import rank

    if plan.grips is None:
        return []
    out: list[tuple[int, int]] = []
    sel = plan.selection
    if sel.grip is not None and plan.grips[sel.grip - 1].poses:
        out.append((sel.grip, sel.grip_pose or 0))
    for ev in rank(plan.grips, plan.grip_scores):
        if len(out) >= top:
            break
        if ev.poses and all(ev.candidate != c for c, _ in out):
            out.append((ev.candidate, 0))
    return out[:top]


def verify_plan(plan, top: int = 1, *, settings: SimSettings = DEFAULT_SETTINGS, force: float | None = None,
                friction: float | None = None) -> list[VerifyResult]:
    """Simulate the ``top`` best grasps of a :class:`~gripselect.planner.Plan` (the
    selected one first); [] when the plan has no feasible grasp.

    The part rests on the table as planned (``plan.placement``); a plan made without
    a pose on the table is tested on the part's most probable stable pose.  The
    density is the plan's; ``force`` (N per pad) and ``friction`` override the
    gripper's.
    """
    if top < 1:
        raise UsageError(f"top must be at least 1, found {top}")
    require_sim()
    grasps = plan_grasps(plan, top)
    if not grasps:
        return []
    gripper = plan.setup.gripper
    placement = plan.placement or default_placement(plan.part)
    sim = simulator(plan.part, gripper, placement.part2world, plan.setup.density, settings)
    out = []
    for cid, index in grasps:
        pose = plan.grips[cid - 1].poses[index]
        needed = analytic_force(plan.part, plan.candidate(cid), pose, gripper, plan.setup.density, placement.up,
                                settings.shake_accel, friction)
        out.append(sim.run(pose.gripper2part, opening=pose.opening, pre_opening=pose.pre_opening, force=force,
                           friction=friction, candidate=cid, pose=index, force_needed=needed,
                           faces=plan.candidate(cid).faces))
    return out


def verify_pose(part, gripper, gripper2part: np.ndarray, *, opening: float, pre_opening: float | None = None,
                part2world: np.ndarray | None = None, density: float = 2700.0, force: float | None = None,
                friction: float | None = None, settings: SimSettings = DEFAULT_SETTINGS, candidate: int | None = None,
                pose: int | None = None, force_needed: float | None = None, faces=None) -> VerifyResult:
    """Simulate one grasp given directly.

    gripper2part : (4, 4) mm.  opening : the part's width between the pads (mm).
    part2world : the part on the table (mm; default: its most probable stable pose).
    density : kg/m³.  force : N per pad (default the gripper's).  friction : μ
    (default the gripper's pads').  faces : the two contact faces' names, if known
    (the pads then touch only them; see :meth:`GraspSim.run`).
    """
    if part2world is None:
        part2world = default_placement(part).part2world
    sim = simulator(part, gripper, part2world, density, settings)
    return sim.run(np.asarray(gripper2part, dtype=float), opening=float(opening), pre_opening=pre_opening, force=force,
                   friction=friction, candidate=candidate, pose=pose, force_needed=force_needed, faces=faces)
