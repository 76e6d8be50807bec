"""The public API (``gripselect.plan``): :func:`plan` runs read → faces → extract → filter → score → select.

    >>> from gripselect import plan
    >>> p = plan("cube.flat", gripper="cdws-gripper", vise="cdws-vise",
    ...          rest_on="f4", expose=["S2"], scoring="seed")
    >>> p.selection.clamp, p.selection.grip
    (1, 2)
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from pathlib import Path
from typing import Mapping, NamedTuple, Sequence

from .constraints import Evaluation, coarse_clamps, coarse_grips, part_mass, pose_clamp, pose_grip
from .devices import Gripper, Setup, Vise, load_gripper, load_vise, MATERIALS
from .errors import GripselectError, UsageError
from .extract import CANDIDATE_KINDS, Candidate, extract
from .part import Part
from .score import SCORERS, Score, seed_score
from .geometry import compose
from .poses import GraspOptions, Load
from .select import Ranking, Selection, select
from .tolerances import DEFAULT_TOLERANCES, Tolerances
from .world import Placement, place

__all__ = ["Plan", "Selected", "plan", "plan_all", "STAGES"]

STAGES = ("read", "faces", "extract", "filter", "score", "select")
POSING = ("auto", "all", "best")
#: above this many planar faces, pairs wider than the widest device opening are left
#: out of the candidates (and counted in a note): on big parts the pairs across many
#: features outnumber the useful ones
LARGE_PART_FACES = 500
#: with posing="auto", every candidate is posed when at most this many evaluations
#: (grips + clamps) pass the coarse filters
AUTO_POSE_ALL = 60


class Selected(NamedTuple):
    """The selected grip or clamp: its :class:`Candidate` and its chosen pose (a
    :class:`~gripselect.poses.GraspPose` or :class:`~gripselect.poses.ClampPose`; None
    when the plan was made without poses, ``geometry=False``)."""

    candidate: Candidate
    pose: object | None

    def __repr__(self) -> str:
        c = self.candidate
        return f"<Selected #{c.id} {c.faces[0]} & {c.faces[1]}, {c.width:.4g} mm, pose {'none' if self.pose is None else 'set'}>"


@dataclass(frozen=True, eq=False)
class Plan:
    """Everything one planning job found.

    grips / clamps : one :class:`Evaluation` per candidate (None when that device was
        not given), in candidate order.
    grip_scores / clamp_scores : candidate id → :class:`Score`.
    timings : seconds per stage.
    notes : what the user should know about how the plan was made.
    """

    part: Part
    setup: Setup
    placement: Placement | None
    tolerances: Tolerances
    scoring: str
    candidates: tuple[Candidate, ...]
    grips: tuple[Evaluation, ...] | None
    clamps: tuple[Evaluation, ...] | None
    grip_scores: Mapping[int, Score]
    clamp_scores: Mapping[int, Score]
    selection: Selection
    timings: Mapping[str, float]
    notes: tuple[str, ...] = ()
    stable_poses: tuple = ()

    def candidate(self, cid: int) -> Candidate:
        return self.candidates[cid - 1]

    @property
    def feasible(self) -> bool:
        return self.selection.status == "ok"

    def _selected(self, cid, evals, index) -> Selected | None:
        if cid is None or evals is None:
            return None
        ev = next(e for e in evals if e.candidate == cid)
        return Selected(self.candidate(cid), ev.poses[index] if index is not None and ev.poses else None)

    @property
    def selected_grip(self) -> Selected | None:
        """The selected grip: ``(candidate, pose)`` (a :class:`Selected`), or None when
        no grip was selected (no gripper, or nothing feasible)."""
        return self._selected(self.selection.grip, self.grips, self.selection.grip_pose)

    @property
    def selected_clamp(self) -> Selected | None:
        """The selected clamp: ``(candidate, pose)`` (a :class:`Selected`), or None when
        no clamp was selected (no vise, or nothing feasible)."""
        return self._selected(self.selection.clamp, self.clamps, self.selection.clamp_pose)

    def __repr__(self) -> str:
        sel = self.selection
        parts = [f"part {self.part.name!r}", f"{len(self.candidates)} candidates", f"status {sel.status}"]
        if sel.grip is not None:
            parts.append(f"grip #{sel.grip}")
        if sel.clamp is not None:
            parts.append(f"clamp #{sel.clamp}")
        return f"<gripselect.Plan({', '.join(parts)})>"


def _faces_interference(cg: Candidate, grip: Evaluation, cc: Candidate, clamp: Evaluation, gripper, vise):
    """(why, grip pose, clamp pose) under ``handover="faces"``: the thesis' shared-face
    test, then, with poses, the fingers at the grasp against the vise (jaws, parallels,
    bed) at the clamp."""
    from .handover import faces_conflict

    shared = faces_conflict(cg.faces, cc.faces, clamp.candidate)
    if shared is not None:
        return shared.message, None, None
    if not grip.poses or not clamp.poses:
        return None, (0 if grip.poses else None), (0 if clamp.poses else None)
    from .collision import boxes_collide, gripper_boxes, vise_boxes

    fingers = gripper_boxes(gripper, cg.width)
    jaws = vise_boxes(vise, cc.width)
    example = None
    for j, cp in enumerate(clamp.poses):
        v2p = cp.vise2part
        for i, gp in enumerate(grip.poses):
            hits = boxes_collide(fingers, gp.gripper2part, jaws, v2p)
            if not hits:
                return None, i, j
            example = example or hits[0]
    n = len(grip.poses) * len(clamp.poses)
    return (f"at all {n} pose pairs the gripper would collide with the vise at handover "
            f"(e.g. {example[0]} with {example[1]})"), None, None


#: at the hand-over, grasps are re-posed against the jaw tops for this many of a
#: clamp's best poses
REPOSE_CLAMP_POSES = 2


class _Handover:
    """The geometric hand-over test of one plan (``handover="geometry"``), with the
    grasps re-posed for the vise where the table's poses all collide.

    ``__call__(grip, clamp)`` → (why, grip pose index, clamp pose index), the
    interference function :func:`gripselect.select.select` takes.  Grasp poses found
    for the hand-over are kept in ``extra[grip id]`` and appended to that grip's poses
    in the plan (their index counts on from the table's poses).
    """

    def __init__(self, by_id, gripper, vise, clearance, repose, cache: dict | None = None):
        self.by_id = by_id
        self.gripper = gripper
        self.vise = vise
        self.clearance = clearance
        self.repose = repose  # (candidate, clamp pose) -> list of GraspPose, or None
        self.extra: dict[int, list] = {}
        self.conflicts: dict[tuple[int, int], object] = {}
        self._tried: set = set()
        # the test of one grasp pose against one clamp pose, kept across the plan's
        # passes (the refined second pass meets the same pose pairs again)
        self._cache = {} if cache is None else cache

    def _conflict(self, cg, gp, cc, cp, exact: bool = False):
        """The conflict of a grasp pose with a clamp pose (kept), or None; ``exact``:
        its message must give the least distance (see handover.conflict), as the first
        conflict of a pair of candidates is reported; the others only count."""
        from .handover import conflict

        hit = self._kept(gp, cp)
        if hit is None or (exact and hit[2] is not None and not hit[2].exact):
            hit = self._cache[(id(gp), id(cp))] = (gp, cp, conflict(cg, gp, cc, cp, self.gripper, self.vise,
                                                                   self.clearance, exact=exact))
        return hit[2]

    def _kept(self, gp, cp):
        """The kept test of this pose pair, (grasp pose, clamp pose, conflict or None), or
        None when it was not tested (a key of ids can outlive its poses: checked)."""
        hit = self._cache.get((id(gp), id(cp)))
        return hit if hit is not None and hit[0] is gp and hit[1] is cp else None

    def _counted(self, cg, gposes, cc, cp) -> list:
        """For a clamp pose against every grasp pose: the conflicts that only count
        (not the first, reported one), settled by their nearest vertices all at once
        (handover.near_vertices) where they can be, as handover.conflict would settle
        them one by one (the same distances and messages); None where a pair needs the
        full test."""
        from .handover import near_vertices, patches_conflict

        out: list = [None] * len(gposes)
        todo = []
        for i, gp in enumerate(gposes):
            out[i] = self._kept(gp, cp)  # measured before: kept
            if out[i] is None:
                todo.append(i)
        if len(todo) > 1:
            for i, d in zip(todo, near_vertices(cg, [gposes[i] for i in todo], cc, cp, self.clearance)):
                if d is not None:
                    why = patches_conflict(d, self.clearance, False)
                    out[i] = self._cache[(id(gposes[i]), id(cp))] = (gposes[i], cp, why)
        return out

    def __call__(self, grip: Evaluation, clamp: Evaluation):
        cg, cc = self.by_id[grip.candidate], self.by_id[clamp.candidate]
        if not grip.poses or not clamp.poses:
            return None, (0 if grip.poses else None), (0 if clamp.poses else None)
        first = None
        for j, cp in enumerate(clamp.poses):
            gposes = list(grip.poses) + self.extra.get(grip.candidate, [])
            counted = None
            for i, gp in enumerate(gposes):
                if first is not None and counted is None:
                    counted = self._counted(cg, gposes, cc, cp)
                why = counted[i][2] if counted is not None and counted[i] is not None else \
                    self._conflict(cg, gp, cc, cp, exact=first is None)
                if why is None:
                    return None, i, j
                first = first or why
        if self.repose is not None:
            for j, cp in enumerate(clamp.poses[:REPOSE_CLAMP_POSES]):
                key = (grip.candidate, clamp.candidate, j)
                if key in self._tried:
                    continue
                self._tried.add(key)
                for gp in self.repose(cg, cp):
                    if self._conflict(cg, gp, cc, cp) is None:
                        extra = self.extra.setdefault(grip.candidate, [])
                        extra.append(gp)
                        return None, len(grip.poses) + len(extra) - 1, j
        self.conflicts[(grip.candidate, clamp.candidate)] = first
        n = len(grip.poses) * len(clamp.poses)
        return f"at all {n} pose pairs, e.g. {first.message}", None, None


def _explain_handover(selection: Selection, part: Part, by_id, grips, clamps, ho, gripper, vise, clearance,
                      replan: dict | None) -> Selection:
    """A ``no_handover`` selection with what would fix it, as measured facts: how much
    of the part the best clamp leaves above the jaws, what the best pair collides with
    and how much higher it would have to be, and which other built-in vise works."""
    import dataclasses

    from .geometry import transform_points

    out: list[str] = []
    c_ev = clamps[selection.clamp - 1] if selection.clamp is not None else None
    g_ev = grips[selection.pick_grip - 1] if selection.pick_grip is not None else None
    if c_ev is not None and c_ev.poses:
        cp = c_ev.poses[0]
        top = float(transform_points(cp.part2vise, part.vertices)[:, 2].max())
        free = top - vise.grip_band
        opts = GraspOptions()
        need = opts.table_clearance + gripper.tip_margin + gripper.min_contact_width
        out.append(f"clamp #{c_ev.candidate} leaves {max(0.0, free):.1f} mm of the part free above the jaws; a grasp "
                   f"above them needs at least {need:.1f} mm ({opts.table_clearance:g} mm clearance + "
                   f"{gripper.tip_margin:g} mm fingertip margin + {gripper.min_contact_width:g} mm of contact)")
        why = None if ho is None or g_ev is None else ho.conflicts.get((g_ev.candidate, c_ev.candidate))
        if why is not None and why.kind == "bodies" and why.depth > 0 and "jaw" in why.message:
            lift = why.depth + opts.table_clearance
            left = cp.depth - lift
            if left >= vise.min_clamp_depth:
                out.append(f"grip #{g_ev.candidate} at clamp #{c_ev.candidate}: {why.message}; its lowest point is "
                           f"{why.depth:.1f} mm below the jaw tops, so parallels {lift:.1f} mm taller would clear "
                           f"them (the clamp depth would then be {left:.1f} mm)")
            else:
                out.append(f"grip #{g_ev.candidate} at clamp #{c_ev.candidate}: {why.message}; its lowest point is "
                           f"{why.depth:.1f} mm below the jaw tops, more than taller parallels can make up (the "
                           f"clamp depth is {cp.depth:.1f} mm, the minimum {vise.min_clamp_depth:g} mm)")
        elif why is not None:
            out.append(f"grip #{g_ev.candidate} at clamp #{c_ev.candidate}: {why.message}")
    if replan is not None:
        from .devices import builtin_devices, load_device

        for name in sorted(builtin_devices()):
            if name == vise.name:
                continue
            try:
                other = load_device(name)
            except GripselectError:
                continue
            if not isinstance(other, Vise):
                continue
            try:
                alt = plan(part, gripper=gripper, vise=other, suggest=False, **replan)
            except GripselectError:
                continue
            if alt.selection.status == "ok":
                out.append(f"the built-in vise {name} works with this gripper (clamp #{alt.selection.clamp}, "
                           f"grip #{alt.selection.grip})")
    return dataclasses.replace(selection, suggestions=tuple(out))


def _memo(part: Part, key: tuple, make):
    """What does not depend on the devices (stable poses, candidates, the collision
    scene), computed once per part and kept on it: a second plan of the same Part with
    other devices (or the no_handover suggestions' plans) reuses it.  Everything kept is
    immutable."""
    cache = part.__dict__.setdefault("_plan_memo", {})
    if key not in cache:
        if len(cache) > 16:
            cache.clear()
        cache[key] = make()
    return cache[key]


def _room_needed(g, v, grasp_options) -> tuple[float, float]:
    """(need, step), mm: the least free space in front of a contact face any device's
    contact needs (the gripper's pad and finger with the contact gap, as
    :func:`gripselect.poses.grasp_poses` asks; the vise's jaw with the gap
    :func:`gripselect.poses.clamp_poses` opens it by), and the grid step a face's
    room is sampled at (the gripper's, else a quarter of the jaw's band)."""
    from .poses import CLAMP_GAP, GraspOptions

    needs, steps = [], []
    if g is not None:
        needs.append(g.pad_thickness + g.finger_thickness + (grasp_options or GraspOptions()).contact_gap)
        steps.append(max(min(g.pad_width, g.pad_height) / 4, 0.5))
    if v is not None:
        needs.append(v.jaw_thickness + CLAMP_GAP)
        steps.append(max(min(v.jaw_width, v.grip_band) / 4, 0.5))
    return min(needs), min(steps)


def _scorers(part, by_id, gripper, vise, load, scoring, geometry, placement=None, grasp_options=None, tolerances=None):
    """(grip score, clamp score, grip bound, clamp bound) functions of an evaluation;
    the grip bound knows the pose on the table and the posing's options (see
    :func:`gripselect.score.grip_bound`)."""
    from .score import clamp_bound, grip_bound, pose_score, robust_grip_score

    if scoring == "seed" or not geometry:
        def seed(ev):
            return seed_score(part, by_id[ev.candidate])

        def seed_bound(ev):
            return seed(ev).value

        return seed, seed, seed_bound, seed_bound

    def grip_score(ev):
        if scoring == "robust":
            return robust_grip_score(part, by_id[ev.candidate], ev, gripper, load)
        return pose_score(ev, scoring)

    def clamp_score(ev):
        return pose_score(ev, scoring)

    def gb(ev):
        return grip_bound(part, by_id[ev.candidate], gripper, load, scoring, placement=placement,
                          options=grasp_options, tolerances=tolerances)

    def cb(ev):
        return clamp_bound(part, by_id[ev.candidate], vise, scoring)

    return grip_score, clamp_score, gb, cb


def _all_scores(evaluations, ranking, score_of, scoring) -> dict:
    """A Score for every candidate: practical ones from the ranking; the others their
    (zero) score with the reason; pending ones 0 with their upper bound."""
    out: dict = {}
    if evaluations is None:
        return out
    for ev in evaluations:
        if ev.candidate in ranking.scores:
            out[ev.candidate] = ranking.scores[ev.candidate]
        elif ev.pending:
            bound = ranking.bounds.get(ev.candidate, 0.0)
            out[ev.candidate] = Score(value=0.0, scorer=scoring, breakdown={
                "reason": "not posed: best-first posing stopped before it", "upper_bound": float(bound)})
        else:
            out[ev.candidate] = score_of(ev) if scoring == "seed" else Score(
                value=0.0, scorer=scoring, breakdown={"reason": "no feasible pose" if ev.failures else "no poses generated (--no-geometry)"})
    return out


def _device(value, loader):
    if value is None or isinstance(value, (Gripper, Vise)):
        return value
    return loader(value)


def _as_part(part, units, solid, tolerances, limits, timings: dict) -> Part:
    """``plan()``'s part: a Part as it is; a path read; a trimesh.Trimesh, an OCP
    TopoDS_Shape or an object with a ``.wrapped`` one converted
    (:func:`gripselect.readers.part_from_object`).  Sets timings read and faces."""
    if isinstance(part, Part):
        timings["read"] = timings["faces"] = 0.0
        return part
    t0 = time.perf_counter()
    if isinstance(part, (str, Path)) or hasattr(part, "__fspath__"):
        from .readers import read_part

        part = read_part(part, units=units, solid=solid, tolerances=tolerances, limits=limits)
    else:
        from .readers import part_from_object

        part = part_from_object(part, units=units, solid=solid, tolerances=tolerances, limits=limits)
    total = time.perf_counter() - t0
    inner = dict(part.meta.get("timings", {}))
    timings["read"] = inner.get("read", total - inner.get("faces", 0.0))
    timings["faces"] = inner.get("faces", 0.0)
    return part


def plan(
    part,
    *,
    gripper: Gripper | str | None = None,
    vise: Vise | str | None = None,
    setup: Setup | str | Path | None = None,
    rest_on: str | None = None,
    expose: Sequence[str] = (),
    scoring: str = "default",
    units: str | None = None,
    solid: int | None = None,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
    geometry: bool = True,
    grasp_options=None,
    stable=None,
    material: str | None = None,
    density: float | None = None,
    limits=None,
    posing: str = "auto",
    handover: str | None = None,
    handover_clearance: float | None = None,
    min_contact_width: float | None = None,
    suggest: bool = True,
    progress=None,
) -> Plan:
    """Plan the grip and the clamp for a part.

    part : a :class:`Part`, a path to any supported file, a ``trimesh.Trimesh``, an OCP
        ``TopoDS_Shape`` or an object with a ``.wrapped`` one (build123d, CadQuery);
        in-memory models are in mm unless ``units`` says otherwise.
    gripper, vise : device objects, built-in names or device-file paths; either may be
        None (then only the other is planned).  A ``setup`` (object or setup-file path)
        supplies devices, pose and exposed entities; explicit arguments override it.
    rest_on : what lies on the table (face/entity name or direction); None = unknown,
        so the orientation filter does not run (a note says so).
    expose : entities the vise must leave exposed.
    scoring : one of :data:`gripselect.score.SCORERS`.
    geometry : generate concrete poses and run the finger, palm, table, vise and
        interference checks (False: the thesis' filters only).
    grasp_options : a :class:`gripselect.poses.GraspOptions` (approach step, table
        clearance, …).
    stable : with ``rest_on="auto"``, the :class:`~gripselect.world.StablePose` to use
        (default: the most probable); see :func:`plan_all`.
    material, density : the part's material (a name in
        :data:`gripselect.devices.MATERIALS`) or density (kg/m³) for its mass; default
        from the setup, else aluminium.
    limits : a :class:`gripselect.limits.Limits` for reading ``part`` from a file (largest
        file, most faces); None: the environment's or the defaults.
    posing : ``all`` poses every candidate that passes the coarse filters (every
        candidate then lists its feasible poses and failures); ``best`` poses best
        first and stops once no unposed candidate could beat the selection (the same
        selection, far fewer poses on big parts); ``auto`` (default) is ``all`` up to
        AUTO_POSE_ALL evaluations, else ``best``.
    handover : ``geometry`` (the default; ``faces`` with ``scoring="seed"``): a grip and
        a clamp conflict when their contact patches come within ``handover_clearance``
        (mm, default 5, or the setup's) on the part, or the gripper's bodies hit the vise
        when it closes, at release or along the retreat; grasps are re-posed against the
        jaw tops where needed.  ``faces``: the thesis' shared-face rule plus the bodies at
        the grasp.  See :mod:`gripselect.handover`.
    min_contact_width : overrides the gripper's ``pad.min_contact_width`` (mm).
    suggest : with status ``no_handover``, try the other built-in vises and say which
        would work (one plan each).
    progress : a callable ``progress(stage, detail)`` told of each stage as it starts
        (``"read"``, ``"stable poses"``, ``"extract"``, ``"filter"``, ``"pose"``,
        ``"hand-over"``, ``"suggest"``) with a short text such as ``"posing grip #12
        (9 of 47 posed)"``; the CLI shows it as a status line on a terminal.

    Returns a :class:`Plan`: every candidate's evaluation per device, the scores, and
    the selection (``plan.selected_grip`` / ``plan.selected_clamp``).

    Raises UsageError for arguments that do not fit together (no device, an unknown
    scoring, posing or material, a part object of another type); ReadError for a part
    that cannot be read; DeviceError for a bad device; SetupError for a rest pose or
    exposed entity the part does not have; LimitError past the reading limits.
    """
    from .devices import load_setup

    from .arguments import check_plan_arguments, number, one_or_many, rest_on_argument

    check_plan_arguments(gripper=gripper, vise=vise, setup=setup, rest_on=rest_on, scoring=scoring, units=units,
                         solid=solid, tolerances=tolerances, geometry=geometry, grasp_options=grasp_options,
                         material=material, posing=posing, suggest=suggest)
    rest_on = rest_on_argument(rest_on)
    expose = one_or_many("expose", expose)
    density = number("density", density, low=0.0, high=30000.0, unit="kg/m³", low_open=True)
    if progress is not None and not callable(progress):
        raise UsageError(f"progress must be a callable progress(stage, detail), found {type(progress).__name__}")
    say = progress if progress is not None else (lambda stage, detail: None)
    timings: dict[str, float] = {}
    notes: list[str] = []
    if scoring not in SCORERS:
        raise UsageError(f"unknown scoring {scoring!r}; choose one of {', '.join(SCORERS)}")
    from .handover import HANDOVER_CLEARANCE, HANDOVER_MODES

    if handover is None:
        handover = "faces" if scoring == "seed" else "geometry"
    if handover not in HANDOVER_MODES:
        raise UsageError(f"unknown handover {handover!r}; choose one of {', '.join(HANDOVER_MODES)}")
    for name, value in (("handover_clearance", handover_clearance), ("min_contact_width", min_contact_width)):
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))
                                  or not 0 <= value <= 1e9 or (isinstance(value, float) and math.isnan(value))):
            shown = value if not isinstance(value, int) or abs(value) < 10**30 else "a huge integer"
            raise UsageError(f"{name} must be a finite length in mm, at least 0 (and at most 1e9), found {shown!r}")
    if isinstance(setup, (str, Path)):
        setup = load_setup(setup)
    base = setup or Setup(gripper=None, vise=None)
    g = _device(gripper, load_gripper) if gripper is not None else base.gripper
    v = _device(vise, load_vise) if vise is not None else base.vise
    if min_contact_width is not None and g is not None:
        import dataclasses

        g = dataclasses.replace(g, min_contact_width=float(min_contact_width))
    if handover_clearance is None:
        handover_clearance = base.handover_clearance if base.handover_clearance is not None else HANDOVER_CLEARANCE
    if g is None and v is None:
        raise UsageError("give a gripper, a vise or both (or a setup that names them)")
    rest = rest_on if rest_on is not None else base.rest_on
    exposed = tuple(expose) if expose else base.expose
    mat, dens = base.material, base.density
    if material is not None:
        if material not in MATERIALS:
            raise UsageError(f"unknown material {material!r}; known: {', '.join(sorted(MATERIALS))}")
        mat, dens = material, MATERIALS[material]
    if density is not None:  # (checked where it entered: a number above 0, at most 30000 kg/m³)
        mat, dens = "custom", float(density)
    setup = Setup(gripper=g, vise=v, rest_on=rest, expose=exposed, yaw_deg=base.yaw_deg,
                  position_mm=base.position_mm, material=mat, density=dens,
                  acceleration=base.acceleration, path=base.path, handover_clearance=handover_clearance)

    if not isinstance(part, Part):
        say("read", f"reading {Path(part).name if isinstance(part, (str, Path)) else type(part).__name__}")
    part = _as_part(part, units, solid, tolerances, limits, timings)

    placement = None
    stable_list: tuple = () if stable is None else (stable,)
    if rest is None:
        notes.append("no --rest-on given: the part's pose on the table is unknown, so the orientation filter did not run")
    elif rest in ("auto", "all"):
        from .world import stable_poses

        if stable is None:
            from .world import REST_PREFERENCE_FACTOR, preferred_pose

            say("stable poses", f"stable poses of {part.name} ({len(part.faces)} faces)")
            poses = _memo(part, ("stable", tolerances), lambda: stable_poses(part, tolerances))
            stable_list = tuple(poses)
            stable = preferred_pose(poses)
            if stable is poses[0]:
                notes.append(f"--rest-on {rest}: resting on {stable.label}, the most probable of {len(poses)} stable poses "
                             f"(probability {stable.probability:.3f}, margin {stable.margin:.3f})")
            else:
                notes.append(f"--rest-on {rest}: resting flat on {stable.label} (probability {stable.probability:.3f}, "
                             f"margin {stable.margin:.3f}) rather than on {poses[0].label} (probability "
                             f"{poses[0].probability:.3f}, margin {poses[0].margin:.3f}): within a factor of "
                             f"{REST_PREFERENCE_FACTOR:g} as probable and more stable")
        else:
            notes.append(f"--rest-on {rest}: resting on {stable.label} (probability {stable.probability:.3f})")
        placement = place(part, np.asarray(stable.down), yaw_deg=setup.yaw_deg, position_mm=setup.position_mm,
                          tolerances=tolerances, probability=stable.probability)
    else:
        placement = place(part, rest, yaw_deg=setup.yaw_deg, position_mm=setup.position_mm, tolerances=tolerances)
    for entity in exposed:
        part.resolve(entity)  # raises a clear error for unknown names

    if posing not in POSING:
        raise UsageError(f"unknown posing {posing!r}; choose one of {', '.join(POSING)}")
    t0 = time.perf_counter()
    max_width, room, room_key = None, None, None
    if len(part.planar_faces) > LARGE_PART_FACES and posing != "all":
        # on a big part the pairs across many features outnumber the useful ones: those
        # no device opens to, and (when the pairs far outnumber the faces) those of faces
        # no finger or jaw fits in front of
        max_width = max(d.max_opening for d in (g, v) if d is not None)
        if geometry:
            from .poses import faces_without_room
            from .raycast import ray_caster

            room_key = need, step = _room_needed(g, v, grasp_options)

            def room(faces, need=need, step=step):
                say("extract", f"the room in front of {len(faces)} planar faces")
                return faces_without_room(part, ray_caster(part), need, step, tolerances, faces=faces)
    stats: dict = {}
    say("extract", f"pairing {len(part.faces)} faces")
    candidates, stats = _memo(part, ("candidates", tolerances, max_width, room_key), lambda: (
        tuple(extract(part, tolerances, kinds=CANDIDATE_KINDS, stats=stats, max_width=max_width, room=room)), stats))
    if stats.get("too_wide"):
        notes.append(f"{len(part.planar_faces)} planar faces: the {stats['too_wide']} pairs wider than the devices open "
                     f"(over {max_width:g} mm) were left out of the candidates (--posing all keeps them)")
    if stats.get("no_room_pairs"):
        notes.append(f"{len(part.planar_faces)} planar faces: {stats['no_room_faces']} have less than {room_key[0]:g} mm "
                     "free in front of them everywhere (the least a finger or jaw of these devices needs), and their "
                     f"{stats['no_room_pairs']} pairs were left out of the candidates (--posing all keeps them)")
    timings["extract"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    scene = ray = None
    if geometry and candidates:
        from .collision import Scene
        from .raycast import ray_caster

        scene, ray = _memo(part, ("scene",), lambda: Scene(part)), ray_caster(part)
    if geometry and placement is None and g is not None:
        notes.append("no --rest-on given: grasp poses are not checked against the table")
    by_id = {c.id: c for c in candidates}
    say("filter", f"filtering {len(candidates)} candidates")
    load = Load(part_mass(part, setup.density), setup.acceleration, None if placement is None else placement.up)
    coarse_g = coarse_grips(part, candidates, g, placement, tolerances, density=setup.density, geometry=geometry) if g is not None else None
    coarse_c = coarse_clamps(part, candidates, v, exposed, tolerances, geometry=geometry) if v is not None else None
    pending = sum(e.pending for e in (coarse_g or []) + (coarse_c or []))
    eager = posing == "all" or (posing == "auto" and pending <= AUTO_POSE_ALL)
    if geometry and not eager and pending:
        notes.append(f"{pending} candidate evaluations passed the coarse filters: posed best first, stopping once "
                     "nothing unposed could beat the selection (--posing all poses every one)")
    posing_time = [0.0]
    posed = [0]
    # a grip's poses do not depend on the vise: plans of this Part with the same gripper,
    # pose on the table and options (the no_handover suggestions' other vises) share them;
    # they are kept by candidate number, so only for the same candidates (on a big part
    # the pairs left out depend on both devices and on the posing)
    grip_key = ("grips", id(g), None if placement is None else np.asarray(placement.part2world).tobytes(), tolerances,
                grasp_options, setup.density, setup.acceleration, geometry, max_width, room_key)
    held, posed_grips = _memo(part, grip_key, lambda: (g, {}))
    if held is not g:
        posed_grips = {}
    # approaches are posed at the coarse step first; only when that selects nothing are
    # the directions next to the near misses refined (a second pass, see below)
    refined = [False]
    reposed_near = [0]  # near misses of the hand-over's re-posed grasps, in the first pass

    def complete_grip(ev):
        refine = refined[0] and ev.candidate in refinable
        key = (ev.candidate, "refined") if refine else ev.candidate
        hit = posed_grips.get(key)
        if hit is not None:
            return hit
        t = time.perf_counter()
        posed[0] += 1
        say("pose", f"posing grip #{ev.candidate} ({posed[0]} of {pending} posed)")
        report: dict = {}
        out = pose_grip(part, by_id[ev.candidate], ev, g, placement, tolerances, load=load, options=grasp_options,
                        scene=scene, ray=ray, refine=refine, report=report,
                        resume=posed_grips.get((ev.candidate, "resume")) if refine else None)
        posing_time[0] += time.perf_counter() - t
        posed_grips[key] = out
        if not refine and report.get("resume") is not None:
            posed_grips[(ev.candidate, "resume")] = report  # the refinement continues from here
        return out

    posed_clamps: dict[int, Evaluation] = {}

    def complete_clamp(ev):
        hit = posed_clamps.get(ev.candidate)
        if hit is not None:
            return hit
        t = time.perf_counter()
        posed[0] += 1
        say("pose", f"posing clamp #{ev.candidate} ({posed[0]} of {pending} posed)")
        out = pose_clamp(part, by_id[ev.candidate], ev, v, exposed, tolerances, scene=scene)
        posing_time[0] += time.perf_counter() - t
        posed_clamps[ev.candidate] = out
        return out

    refinable: set[int] = set()
    first_g, first_c = coarse_g, coarse_c
    if eager:
        coarse_g = [complete_grip(e) for e in first_g] if first_g is not None else None
        coarse_c = [complete_clamp(e) for e in first_c] if first_c is not None else None
    timings["filter"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    grip_score, clamp_score, grip_bound_of, clamp_bound_of = _scorers(part, by_id, g, v, load, scoring, geometry,
                                                                      placement, grasp_options, tolerances)
    timings["score"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    posing_time[0] = 0.0

    from .poses import Floor, grasp_poses

    tops: dict[int, float] = {}

    reposed: dict = {}  # (candidate, clamp pose) -> (clamp pose, poses, near misses, report) of the first pass

    def repose(cand, cpose):
        opts = grasp_options or GraspOptions()
        # the fingertips clear the jaw tops by the table clearance, and the pads' lower
        # edge (tip_margin above the tips) the jaws' patches by the hand-over clearance
        lift = max(opts.table_clearance, handover_clearance - g.tip_margin)
        height = v.grip_band + lift
        # every gripper point stays above that height, so a part whose top in this clamp
        # pose is not above it cannot be touched there: no search
        if id(cpose) not in tops:
            from .geometry import transform_points

            tops[id(cpose)] = float(transform_points(np.asarray(cpose.part2vise), part.vertices)[:, 2].max())
        if tops[id(cpose)] <= height + tolerances.linear_mm:
            return []
        key = (cand.id, id(cpose))
        hit = reposed.get(key)
        if hit is not None and hit[0] is cpose and (not refined[0] or not hit[2]):
            return hit[1]  # the second pass: nothing near to refine, the same poses
        resume = hit[3] if hit is not None and hit[0] is cpose and refined[0] else None
        t = time.perf_counter()
        say("hand-over", f"re-posing grip #{cand.id} above the vise jaws")
        c2v = compose(cpose.part2vise, np.asarray(cand.contact2part))
        floor = Floor("vise jaws", c2v, height, g.retreat)
        report: dict = {}
        found, _ = grasp_poses(part, cand, g, placement, scene, ray, opts, tolerances, load, floors=(floor,),
                               refine=refined[0], report=report, resume=resume)
        if not refined[0]:
            reposed_near[0] += report.get("near_misses", 0)
            reposed[key] = (cpose, found, report.get("near_misses", 0), report)
        posing_time[0] += time.perf_counter() - t
        return found

    pair_cache: dict = {}

    def run(coarse_g, coarse_c):
        rank_g = Ranking(coarse_g, grip_score, grip_bound_of, complete_grip) if coarse_g is not None else None
        rank_c = Ranking(coarse_c, clamp_score, clamp_bound_of, complete_clamp) if coarse_c is not None else None
        ho = None
        if handover == "faces":
            def interferes(grip: Evaluation, clamp: Evaluation):
                return _faces_interference(by_id[grip.candidate], grip, by_id[clamp.candidate], clamp, g, v)
        else:
            ho = _Handover(by_id, g, v, handover_clearance, repose if geometry else None, cache=pair_cache)
            interferes = ho
        return select(rank_g, rank_c, None, None, interferes), rank_g, rank_c, ho

    selection, rank_g, rank_c, ho = run(coarse_g, coarse_c)
    if selection.status in ("no_grip", "no_handover") and rank_g is not None and geometry:
        # nothing selected at the coarse step: refine the approaches next to the near
        # misses (a feasible window can be narrower than the step) and select again
        refinable.update(e.candidate for e in rank_g.evaluations() if not e.poses and e.details.get("near_misses"))
        if refinable or (selection.status == "no_handover" and reposed_near[0]):
            refined[0] = True
            pending += len(refinable)  # (the progress line counts the refined grips too)
            if eager:
                coarse_g = [complete_grip(e) for e in first_g]
            again = run(coarse_g if eager else first_g, coarse_c if eager else first_c)
            step = (grasp_options or GraspOptions()).approach_step_deg
            from .poses import REFINE_STEP_DEG

            which = [f"{len(refinable)} grip{'s' if len(refinable) != 1 else ''}"] if refinable else []
            if selection.status == "no_handover" and reposed_near[0]:
                which.append("the grasps re-posed above the vise jaws")
            notes.append(f"nothing was selected with approaches {step:g}° apart: the approaches next to the near misses "
                         f"were tried {REFINE_STEP_DEG:g}° apart ({' and '.join(which)}), and the selection is "
                         f"{again[0].status}")
            selection, rank_g, rank_c, ho = again
    if ho is not None and ho.extra and rank_g is not None:
        rank_g.extend_poses(ho.extra)
    grips = tuple(rank_g.evaluations()) if rank_g is not None else None
    clamps = tuple(rank_c.evaluations()) if rank_c is not None else None
    grip_scores = _all_scores(grips, rank_g, grip_score, scoring)
    clamp_scores = _all_scores(clamps, rank_c, clamp_score, scoring)
    if selection.grip is not None and selection.grip_pose is not None:
        # the wrench-space metric, for comparison with the literature: for the chosen grasp
        from .mechanics import ferrari_canny

        import dataclasses

        cand = by_id[selection.grip]
        ev = grips[selection.grip - 1]
        pose = ev.poses[selection.grip_pose]
        eps = ferrari_canny(pose.patches, cand.contact2part, cand.width, part.centroid, g.friction, part.radius)
        # a copy: the evaluation itself may be shared with another plan of this Part
        grips = grips[:selection.grip - 1] + (dataclasses.replace(ev, details={**ev.details, "ferrari_canny_epsilon": eps}),) \
            + grips[selection.grip:]
    if selection.status == "no_handover":
        if suggest:
            say("suggest", "no hand-over: trying the other built-in vises")
        selection = _explain_handover(selection, part, by_id, grips, clamps, ho, g, v, handover_clearance,
                                      dict(setup=setup, rest_on=rest, stable=stable, expose=exposed, scoring=scoring,
                                           tolerances=tolerances, grasp_options=grasp_options, posing=posing,
                                           handover=handover, handover_clearance=handover_clearance,
                                           min_contact_width=min_contact_width) if suggest else None)
    lazy = posing_time[0]
    timings["select"] = time.perf_counter() - t0 - lazy
    timings["filter"] += lazy  # best-first posing is filtering, done on demand
    return Plan(
        part=part,
        setup=setup,
        placement=placement,
        tolerances=tolerances,
        scoring=scoring,
        candidates=candidates,
        grips=grips,
        clamps=clamps,
        grip_scores=grip_scores,
        clamp_scores=clamp_scores,
        selection=selection,
        timings=timings,
        notes=tuple(notes) + tuple(part.warnings),
        stable_poses=stable_list,
    )


def plan_all(part: Part | str | Path, **kwargs) -> list[Plan]:
    """One plan per stable resting pose of the part (``--rest-on all``), most probable first."""
    from .world import stable_poses

    kwargs.pop("rest_on", None)
    tolerances = kwargs.get("tolerances", DEFAULT_TOLERANCES)
    part = _as_part(part, kwargs.pop("units", None), kwargs.pop("solid", None), tolerances, kwargs.pop("limits", None), {})
    poses = _memo(part, ("stable", tolerances), lambda: stable_poses(part, tolerances))
    return [plan(part, rest_on="all", stable=sp, **kwargs) for sp in poses]
