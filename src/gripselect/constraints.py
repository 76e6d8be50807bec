"""FILTER: every constraint a candidate fails, per device (never just the first).

As in the thesis the candidate set is filtered twice: once as grips (the gripper, the
part's pose on the table) and once as clamps (the vise, the entities the task needs
exposed).  Each candidate gets an :class:`Evaluation` per device holding its whole
failure history.

Failure codes are stable strings (DESIGN.md); the thesis' four keep their numbers:
``bad_orientation`` (1), ``too_wide`` (2), ``too_narrow`` (3), ``exposed_face`` (4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable, Sequence

import numpy as np

from .devices import Gripper, Vise
from .extract import Candidate
from .part import Part
from .tolerances import DEFAULT_TOLERANCES, Tolerances
from .world import Placement

__all__ = [
    "part_mass",
    "coarse_grips",
    "pose_grip",
    "coarse_clamps",
    "pose_clamp",
    "Failure",
    "Evaluation",
    "FAILURE_CODES",
    "SEED_CODES",
    "filter_grips",
    "filter_clamps",
    "exposed_faces",
]

#: every failure code, with what it means
FAILURE_CODES = {
    "bad_orientation": "the closing axis runs along the table normal: one jaw would pass under the part",
    "too_wide": "wider than the device opens",
    "too_narrow": "narrower than the device closes",
    "exposed_face": "a contact face is, or lies on, an entity the task needs exposed",
    "collision_part": "the fingers or palm hit the part at the grasp or along the approach",
    "collision_table": "the fingers or palm go below or into the table",
    "finger_does_not_fit": "a finger cannot enter the slot or pocket that leads to its face",
    "small_contact": "the pad covers less than the minimum fraction of itself on the face",
    "slips": "the grasp does not hold the part against gravity and handling loads",
    "jaw_covers_exposed": "a jaw or the vise floor covers an exposed entity",
    "no_floor": "the part cannot rest on the vise floor or parallels with this clamp",
    "shallow_clamp": "the jaws cover less than the minimum clamp depth",
    "overload": "the part is heavier than the device's rated payload",
}
SEED_CODES = {"bad_orientation": 1, "too_wide": 2, "too_narrow": 3, "exposed_face": 4}


@dataclass(frozen=True)
class Failure:
    """One failed constraint: a code from :data:`FAILURE_CODES` and what exactly failed."""

    code: str
    message: str

    @property
    def seed(self) -> int | None:
        """The thesis' failure number, for its four codes."""
        return SEED_CODES.get(self.code)

    def to_dict(self) -> dict:
        out = {"code": self.code, "message": self.message}
        if self.seed is not None:
            out["seed_code"] = self.seed
        return out


@dataclass(frozen=True, eq=False)
class Evaluation:
    """One candidate against one device.

    role : ``grip`` or ``clamp``.
    failures : all failed constraints, in the order the filters ran.
    checks : the filters that ran.
    poses : feasible concrete poses, best first (grasp or clamp poses).
    details : per-filter measurements (e.g. contact fractions, margins).
    pending : the candidate passed the coarse filters but its geometric checks have
        not run (best-first posing stopped before it: see gripselect.select.Ranking).
        A pending candidate is not practical: nothing has shown that it is.
    """

    candidate: int
    device: str
    role: str
    failures: tuple[Failure, ...]
    checks: tuple[str, ...]
    poses: tuple = ()
    details: dict = field(default_factory=dict)
    pending: bool = False

    @property
    def practical(self) -> bool:
        return not self.failures and not self.pending

    @property
    def codes(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(f.code for f in self.failures))

    def __repr__(self) -> str:
        # short, as trimesh's: the whole record (poses, messages) is in the fields
        state = ("not evaluated" if self.pending else "practical" if not self.failures
                 else "failed: " + ", ".join(self.codes))
        return (f"<Evaluation #{self.candidate} as {self.role} with {self.device!r}: {state}, "
                f"{len(self.poses)} pose(s)>")


def _width_failures(c: Candidate, device: Gripper | Vise, tol: Tolerances) -> list[Failure]:
    out = []
    what = "gripper" if isinstance(device, Gripper) else "vise"
    if c.width > device.max_opening + tol.linear_mm:
        out.append(Failure("too_wide", f"{c.width:.3f} mm wide; the {what} {device.name} opens to {device.max_opening:.3f} mm"))
    if c.width < device.min_opening - tol.linear_mm:
        out.append(Failure("too_narrow", f"{c.width:.3f} mm wide; the {what} {device.name} closes to {device.min_opening:.3f} mm"))
    return out


def _summarise(trials, what: str) -> list[Failure]:
    """One failure per code over all poses tried: how many failed that way, and an example."""
    by_code: dict[str, list[tuple[str, str]]] = {}
    for t in trials:
        for code, message in t.failures:
            by_code.setdefault(code, []).append((t.label, message))
    out = []
    n = len(trials)
    for code, items in by_code.items():
        label, message = items[0]
        if n == 1 and label == "all":
            out.append(Failure(code, message))
        else:
            out.append(Failure(code, f"{len(items)} of {n} {what}: {message} (e.g. {label})"))
    return out


def part_mass(part: Part, density: float) -> float:
    """kg, from the volume (mm³) and a density (kg/m³)."""
    return part.volume * 1e-9 * density


def coarse_grips(
    part: Part,
    candidates: Sequence[Candidate],
    gripper: Gripper,
    placement: Placement | None,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
    *,
    density: float | None = None,
    geometry: bool = True,
) -> list[Evaluation]:
    """The cheap filters, on every candidate: width against the opening range; with a
    placement, the orientation filter (the closing axis must be more than
    ``tolerances.orientation_deg`` from the table normal); with a density, the payload.
    With ``geometry`` the survivors are left ``pending`` for :func:`pose_grip`."""
    out = []
    cos_o = math.cos(math.radians(tolerances.orientation_deg))
    mass = part_mass(part, density) if density is not None else None
    for c in candidates:
        failures = _width_failures(c, gripper, tolerances)
        checks = ["width"]
        details: dict = {}
        if placement is not None:
            checks.append("orientation")
            cos = abs(float(c.axis @ placement.up))
            if cos >= cos_o:
                angle = math.degrees(math.acos(min(1.0, cos)))
                failures.append(Failure(
                    "bad_orientation",
                    f"the closing axis is {angle:.1f}° from the table normal (limit {tolerances.orientation_deg:g}°)",
                ))
        if mass is not None:
            checks.append("payload")
            if mass > gripper.payload:
                failures.append(Failure("overload", f"the part weighs {mass:.3f} kg; {gripper.name} is rated for {gripper.payload:g} kg"))
        if geometry and failures:
            details["poses"] = "not generated: the candidate failed " + ", ".join(dict.fromkeys(f.code for f in failures))
        out.append(Evaluation(candidate=c.id, device=gripper.name, role="grip", failures=tuple(failures),
                              checks=tuple(checks), details=details, pending=geometry and not failures))
    return out


def pose_grip(part: Part, cand: Candidate, ev: Evaluation, gripper: Gripper, placement: Placement | None,
              tolerances: Tolerances = DEFAULT_TOLERANCES, *, load=None, options=None, scene=None, ray=None,
              refine: bool = True, report: dict | None = None, resume: dict | None = None) -> Evaluation:
    """Complete a pending grip evaluation: concrete grasp poses with the finger, palm,
    table, contact and holding checks of :mod:`gripselect.poses`.

    ``refine``: see :func:`gripselect.poses.grasp_poses`; the details then say how many
    approaches were near misses a refinement could try (``near_misses``, without it)
    or how many refined directions were tried (``approaches_refined``).  ``report`` and
    ``resume``: as for grasp_poses (a first pass's report resumes its search)."""
    from .poses import GraspOptions, grasp_poses

    if not ev.pending:
        return ev
    options = options or GraspOptions()
    checks = list(ev.checks) + ["contact", "access", "collision"] + (["table"] if placement is not None else [])
    checks += ["holding"] if load is not None else []
    report = {} if report is None else report
    found, trials = grasp_poses(part, cand, gripper, placement, scene, ray, options, tolerances, load,
                                refine=refine, report=report, resume=resume)
    details = dict(ev.details)
    details["approaches_tried"] = len(trials)
    details["approaches_feasible"] = sum(1 for t in trials if not t.failures)
    if report.get("refined"):
        details["approaches_refined"] = report["refined"]
    elif report.get("near_misses") and not refine:
        details["near_misses"] = report["near_misses"]
    failures = list(ev.failures)
    if not found:
        failures.extend(_summarise(trials, "approaches"))
    return Evaluation(candidate=ev.candidate, device=ev.device, role="grip", failures=tuple(failures),
                      checks=tuple(checks), poses=tuple(found), details=details)


def filter_grips(
    part: Part,
    candidates: Sequence[Candidate],
    gripper: Gripper,
    placement: Placement | None,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
    *,
    geometry: bool = True,
    density: float | None = None,
    acceleration: float = 0.5 * 9.80665,
    options=None,
    scene=None,
    ray=None,
) -> list[Evaluation]:
    """Every candidate filtered as a grip: :func:`coarse_grips`, then (with
    ``geometry``) :func:`pose_grip` on every survivor."""
    from .poses import Load

    coarse = coarse_grips(part, candidates, gripper, placement, tolerances, density=density, geometry=geometry)
    load = None
    if density is not None:
        load = Load(mass=part_mass(part, density), acceleration=acceleration, up=None if placement is None else placement.up)
    return [pose_grip(part, c, ev, gripper, placement, tolerances, load=load, options=options, scene=scene, ray=ray)
            for c, ev in zip(candidates, coarse)]


def exposed_faces(part: Part, expose: Iterable[str]) -> dict[str, list[str]]:
    """Face name → the exposed entities that make it exposed."""
    out: dict[str, list[str]] = {}
    for entity in expose:
        for face in part.resolve(entity):
            out.setdefault(face, []).append(entity)
    return out


def coarse_clamps(
    part: Part,
    candidates: Sequence[Candidate],
    vise: Vise,
    expose: Sequence[str] = (),
    tolerances: Tolerances = DEFAULT_TOLERANCES,
    *,
    geometry: bool = True,
) -> list[Evaluation]:
    """The cheap clamp filters on every candidate: width and the exposed-entity filter
    (the thesis' two); with ``geometry`` the survivors are left ``pending`` for
    :func:`pose_clamp`."""
    exposed = exposed_faces(part, expose)
    out = []
    for c in candidates:
        failures = _width_failures(c, vise, tolerances)
        checks = ["width"]
        details: dict = {}
        if expose:
            checks.append("exposed")
            for name in c.faces:
                if name in exposed:
                    ents = exposed[name]
                    what = ", ".join(_describe(part, e, name) for e in ents)
                    failures.append(Failure("exposed_face", f"contact face {name} {what}"))
        if geometry and failures:
            details["poses"] = "not generated: the candidate failed " + ", ".join(dict.fromkeys(f.code for f in failures))
        out.append(Evaluation(candidate=c.id, device=vise.name, role="clamp", failures=tuple(failures),
                              checks=tuple(checks), details=details, pending=geometry and not failures))
    return out


def pose_clamp(part: Part, cand: Candidate, ev: Evaluation, vise: Vise, expose: Sequence[str] = (),
               tolerances: Tolerances = DEFAULT_TOLERANCES, *, scene=None) -> Evaluation:
    """Complete a pending clamp evaluation: concrete clamp poses (floor, clamp depth,
    jaws covering exposed entities, jaws hitting the part)."""
    from .poses import clamp_poses

    if not ev.pending:
        return ev
    found, trials = clamp_poses(part, cand, vise, exposed_faces(part, expose), scene, tolerances)
    details = dict(ev.details)
    details["supports_tried"] = len(trials)
    failures = list(ev.failures)
    if not found:
        failures.extend(_summarise(trials, "ways to stand in the vise"))
    return Evaluation(candidate=ev.candidate, device=ev.device, role="clamp", failures=tuple(failures),
                      checks=tuple(ev.checks) + ("floor", "depth", "collision"), poses=tuple(found), details=details)


def filter_clamps(
    part: Part,
    candidates: Sequence[Candidate],
    vise: Vise,
    expose: Sequence[str] = (),
    tolerances: Tolerances = DEFAULT_TOLERANCES,
    *,
    geometry: bool = True,
    scene=None,
) -> list[Evaluation]:
    """Every candidate filtered as a clamp: :func:`coarse_clamps`, then (with
    ``geometry``) :func:`pose_clamp` on every survivor."""
    coarse = coarse_clamps(part, candidates, vise, expose, tolerances, geometry=geometry)
    return [pose_clamp(part, c, ev, vise, expose, tolerances, scene=scene) for c, ev in zip(candidates, coarse)]


def _describe(part: Part, entity: str, face: str) -> str:
    if entity == face:
        return "is exposed"
    prefix = entity.rstrip("0123456789")
    if prefix == "S":
        return f"lies on exposed surface {entity}"
    if prefix == "e":
        return f"is bounded by exposed edge {entity}"
    return f"belongs to exposed {entity}"
