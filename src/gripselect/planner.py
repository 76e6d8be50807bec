"""The public API (``gripselect.plan``): :func:`plan` runs read → faces → extract → filter → score → select.

    >>> from gripselect import plan
    >>> p = plan("cube.flat", gripper="cdws-gripper", vise="cdws-vise",
    ...          rest_on="f4", expose=["S2"], scoring="seed")
    >>> p.selection.clamp, p.selection.grip
    (1, 2)
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from pathlib import Path
from typing import Mapping, NamedTuple, Sequence

from .constraints import Evaluation, coarse_clamps, coarse_grips, part_mass, pose_clamp, pose_grip
from .devices import Gripper, Setup, Vise, load_gripper, load_vise, MATERIALS
from .errors import UsageError
from .extract import CANDIDATE_KINDS, Candidate, extract
from .part import Part
from .score import SCORERS, Score, seed_score
from .poses import Load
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


def _interference(cg: Candidate, grip: Evaluation, cc: Candidate, clamp: Evaluation, gripper, vise):
    """(why, grip pose, clamp pose): the thesis' shared-face test, then, with poses, the
    fingers at the grasp against the vise (jaws, parallels, bed) at the clamp."""
    shared = set(cg.faces) & set(cc.faces)
    if shared:
        return f"shares face {', '.join(sorted(shared))} with clamp #{clamp.candidate}", None, None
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


def _scorers(part, by_id, gripper, vise, load, scoring, geometry):
    """(grip score, clamp score, grip bound, clamp bound) functions of an evaluation."""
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
        return grip_bound(part, by_id[ev.candidate], gripper, load, scoring)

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

    Returns a :class:`Plan`: every candidate's evaluation per device, the scores, and
    the selection (``plan.selected_grip`` / ``plan.selected_clamp``).

    Raises UsageError for arguments that do not fit together (no device, an unknown
    scoring, posing or material, a part object of another type); ReadError for a part
    that cannot be read; DeviceError for a bad device; SetupError for a rest pose or
    exposed entity the part does not have; LimitError past the reading limits.
    """
    from .devices import load_setup

    timings: dict[str, float] = {}
    notes: list[str] = []
    if scoring not in SCORERS:
        raise UsageError(f"unknown scoring {scoring!r}; choose one of {', '.join(SCORERS)}")
    if isinstance(setup, (str, Path)):
        setup = load_setup(setup)
    base = setup or Setup(gripper=None, vise=None)
    g = _device(gripper, load_gripper) if gripper is not None else base.gripper
    v = _device(vise, load_vise) if vise is not None else base.vise
    if g is None and v is None:
        raise UsageError("give a gripper, a vise or both (or a setup that names them)")
    rest = rest_on if rest_on is not None else base.rest_on
    exposed = tuple(expose) if expose else base.expose
    mat, dens = base.material, base.density
    if material is not None:
        if material not in MATERIALS:
            raise UsageError(f"unknown material {material!r}; known: {', '.join(sorted(MATERIALS))}")
        mat, dens = material, MATERIALS[material]
    if density is not None:
        if not (isinstance(density, (int, float)) and np.isfinite(density) and 0 < density <= 30000):
            raise UsageError(f"--density must be a positive density in kg/m³ (at most 30000), found {density!r}")
        mat, dens = "custom", float(density)
    setup = Setup(gripper=g, vise=v, rest_on=rest, expose=exposed, yaw_deg=base.yaw_deg,
                  position_mm=base.position_mm, material=mat, density=dens,
                  acceleration=base.acceleration, path=base.path)

    part = _as_part(part, units, solid, tolerances, limits, timings)

    placement = None
    if rest is None:
        notes.append("no --rest-on given: the part's pose on the table is unknown, so the orientation filter did not run")
    elif rest in ("auto", "all"):
        from .world import stable_poses

        if stable is None:
            poses = stable_poses(part, tolerances)
            stable = poses[0]
            notes.append(f"--rest-on {rest}: resting on {stable.label}, the most probable of {len(poses)} stable poses "
                         f"(probability {stable.probability:.3f})")
        else:
            notes.append(f"--rest-on {rest}: resting on {stable.label} (probability {stable.probability:.3f})")
        placement = place(part, np.asarray(stable.down), yaw_deg=setup.yaw_deg, position_mm=setup.position_mm,
                          tolerances=tolerances, probability=stable.probability)
    else:
        placement = place(part, rest, yaw_deg=setup.yaw_deg, position_mm=setup.position_mm, tolerances=tolerances)
    for entity in exposed:
        part.resolve(entity)  # raises a clear error for unknown names

    t0 = time.perf_counter()
    max_width = None
    if len(part.planar_faces) > LARGE_PART_FACES:
        max_width = max(d.max_opening for d in (g, v) if d is not None)
    stats: dict = {}
    candidates = tuple(extract(part, tolerances, kinds=CANDIDATE_KINDS, stats=stats, max_width=max_width))
    if stats.get("too_wide"):
        notes.append(f"{len(part.planar_faces)} planar faces: the {stats['too_wide']} pairs wider than the devices open "
                     f"(over {max_width:g} mm) were left out of the candidates")
    timings["extract"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    scene = ray = None
    if geometry and candidates:
        from .collision import Scene
        from .raycast import ray_caster

        scene, ray = Scene(part), ray_caster(part)
    if geometry and placement is None and g is not None:
        notes.append("no --rest-on given: grasp poses are not checked against the table")
    by_id = {c.id: c for c in candidates}
    load = Load(part_mass(part, setup.density), setup.acceleration, None if placement is None else placement.up)
    coarse_g = coarse_grips(part, candidates, g, placement, tolerances, density=setup.density, geometry=geometry) if g is not None else None
    coarse_c = coarse_clamps(part, candidates, v, exposed, tolerances, geometry=geometry) if v is not None else None
    pending = sum(e.pending for e in (coarse_g or []) + (coarse_c or []))
    if posing not in POSING:
        raise UsageError(f"unknown posing {posing!r}; choose one of {', '.join(POSING)}")
    eager = posing == "all" or (posing == "auto" and pending <= AUTO_POSE_ALL)
    if geometry and not eager and pending:
        notes.append(f"{pending} candidate evaluations passed the coarse filters: posed best first, stopping once "
                     "nothing unposed could beat the selection (--posing all poses every one)")
    posing_time = [0.0]

    def complete_grip(ev):
        t = time.perf_counter()
        out = pose_grip(part, by_id[ev.candidate], ev, g, placement, tolerances, load=load, options=grasp_options,
                        scene=scene, ray=ray)
        posing_time[0] += time.perf_counter() - t
        return out

    def complete_clamp(ev):
        t = time.perf_counter()
        out = pose_clamp(part, by_id[ev.candidate], ev, v, exposed, tolerances, scene=scene)
        posing_time[0] += time.perf_counter() - t
        return out

    if eager:
        coarse_g = [complete_grip(e) for e in coarse_g] if coarse_g is not None else None
        coarse_c = [complete_clamp(e) for e in coarse_c] if coarse_c is not None else None
    timings["filter"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    grip_score, clamp_score, grip_bound_of, clamp_bound_of = _scorers(part, by_id, g, v, load, scoring, geometry)
    rank_g = Ranking(coarse_g, grip_score, grip_bound_of, complete_grip) if coarse_g is not None else None
    rank_c = Ranking(coarse_c, clamp_score, clamp_bound_of, complete_clamp) if coarse_c is not None else None
    timings["score"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    posing_time[0] = 0.0

    def interferes(grip: Evaluation, clamp: Evaluation):
        return _interference(by_id[grip.candidate], grip, by_id[clamp.candidate], clamp, g, v)

    selection = select(rank_g, rank_c, None, None, interferes)
    grips = tuple(rank_g.evaluations()) if rank_g is not None else None
    clamps = tuple(rank_c.evaluations()) if rank_c is not None else None
    grip_scores = _all_scores(grips, rank_g, grip_score, scoring)
    clamp_scores = _all_scores(clamps, rank_c, clamp_score, scoring)
    if selection.grip is not None and selection.grip_pose is not None:
        # the wrench-space metric, for comparison with the literature: for the chosen grasp
        from .mechanics import ferrari_canny

        cand = by_id[selection.grip]
        pose = grips[selection.grip - 1].poses[selection.grip_pose]
        grips[selection.grip - 1].details["ferrari_canny_epsilon"] = ferrari_canny(
            pose.patches, cand.contact2part, cand.width, part.centroid, g.friction, part.radius)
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
    )


def plan_all(part: Part | str | Path, **kwargs) -> list[Plan]:
    """One plan per stable resting pose of the part (``--rest-on all``), most probable first."""
    from .world import stable_poses

    kwargs.pop("rest_on", None)
    tolerances = kwargs.get("tolerances", DEFAULT_TOLERANCES)
    part = _as_part(part, kwargs.pop("units", None), kwargs.pop("solid", None), tolerances, kwargs.pop("limits", None), {})
    return [plan(part, rest_on="all", stable=sp, **kwargs) for sp in stable_poses(part, tolerances)]
