"""Verify the grasps of a plan file (``gripselect plan --json`` output) against its part:
the engine of ``gripselect verify PART PLAN.json``.

The plan file gives the grasp poses (``gripper2part`` matrices, openings), the gripper
(its full description under ``devices.gripper``, or its built-in name), the part's pose
on the table (``setup.part2world``) and its density (``setup.density_kg_m3``).  The part
itself is read again from PART and checked against the plan (volume and face count).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from . import DEFAULT_SETTINGS, PlanFileError, SimSettings, VerifyResult

__all__ = ["PlanGrasp", "read_plan_file", "plan_gripper", "plan_file_grasps", "verify_plan_file"]

PLAN_SCHEMA = "gripselect.plan/1"
#: the largest plan file read (bytes)
PLAN_FILE_MAX_BYTES = 256 << 20


def _json_kind(value) -> str:
    kinds = {dict: "an object", list: "an array", str: "a string", bool: "true/false", type(None): "null"}
    return kinds.get(type(value), "a number" if isinstance(value, (int, float)) else type(value).__name__) + \
        (f" ({value!r})" if isinstance(value, (str, int, float)) and not isinstance(value, bool) else "")


@dataclass(frozen=True)
class PlanGrasp:
    """One grasp read from a plan file (mm)."""

    candidate: int
    pose: int
    gripper2part: np.ndarray
    opening: float
    pre_opening: float | None
    force_needed: float | None
    faces: tuple[str, ...] = ()


def read_plan_file(path: str | Path) -> dict:
    """The plan document; :class:`PlanFileError` unless it is a ``gripselect.plan/1`` file."""
    from ..gate import read_text

    # the input gate: a regular file (a link loop, a pipe, a device named as such), read
    # with a bound: a plan file is a few MB at most
    text = read_text(path, PLAN_FILE_MAX_BYTES, "plan file", PlanFileError, missing="plan file",
                     not_text="not a text file; expected the JSON of `gripselect plan --json`")
    try:
        doc = json.loads(text)
    except RecursionError:
        raise PlanFileError(f"{path}: the JSON is nested too deeply; not a plan file") from None
    except json.JSONDecodeError as exc:
        raise PlanFileError(f"{path}:{exc.lineno}: not valid JSON ({exc.msg}); expected the JSON of `gripselect plan --json`") from None
    schema = doc.get("schema") if isinstance(doc, dict) else None
    if schema == "gripselect.plans/1":
        raise PlanFileError(f"{path}: holds one plan per stable pose (--rest-on all); write the plan of one pose "
                            "(--rest-on FACE or auto) and verify that")
    if schema != PLAN_SCHEMA:
        found = f"schema {schema!r}" if schema is not None else ("no 'schema' field" if isinstance(doc, dict) else f"a JSON {type(doc).__name__}")
        raise PlanFileError(f"{path}: not a gripselect plan: expected schema {PLAN_SCHEMA!r}, found {found}")
    for key in ("part", "devices", "setup", "candidates", "selection"):
        if key not in doc:
            raise PlanFileError(f"{path}: not a complete gripselect plan: the field {key!r} is missing")
    for key, kind in (("part", dict), ("devices", dict), ("setup", dict), ("candidates", list), ("selection", dict)):
        if not isinstance(doc[key], kind):
            raise PlanFileError(f"{path}: {key} must be a JSON {'object' if kind is dict else 'array'}, found "
                                f"{_json_kind(doc[key])}")
    for key in ("gripper", "vise"):
        value = doc["devices"].get(key)
        if value is not None and not isinstance(value, dict):
            raise PlanFileError(f"{path}: devices.{key} must be a JSON object or null, found {_json_kind(value)}")
    for key in ("grip", "clamp"):
        value = doc["selection"].get(key)
        if value is not None and not isinstance(value, dict):
            raise PlanFileError(f"{path}: selection.{key} must be a JSON object or null, found {_json_kind(value)}")
    for i, c in enumerate(doc["candidates"]):
        if not isinstance(c, dict) or isinstance(c.get("id"), bool) or not isinstance(c.get("id"), int):
            raise PlanFileError(f"{path}: candidates[{i}] must be an object with an integer id, found {_json_kind(c)}")
        for key in ("grip", "clamp"):
            if c.get(key) is not None and not isinstance(c[key], dict):
                raise PlanFileError(f"{path}: candidates[{i}].{key} must be a JSON object, found {_json_kind(c[key])}")
    return doc


def plan_gripper(doc: dict, override=None, where: str = "plan"):
    """The gripper: ``override`` (a name, file or Gripper) if given, else the plan's
    (rebuilt from its full description, or loaded by its built-in name)."""
    from ..devices import Gripper, load_gripper

    if override is not None:
        return override if isinstance(override, Gripper) else load_gripper(override)
    desc = (doc.get("devices") or {}).get("gripper")
    if not isinstance(desc, dict):
        raise PlanFileError(f"{where}: the plan has no gripper (devices.gripper is null); give one with --gripper")
    from ..devices import _NOT_SUMMARY

    # the plan's devices.gripper is the device's summary(): every plain field (not the
    # path, nor the [tcp]/[joints] frames, which the simulation does not use)
    names = [f.name for f in fields(Gripper) if f.name not in _NOT_SUMMARY]
    present = [n for n in names if n in desc]
    if len(present) > 1 and len(present) < len(names):
        missing = [n for n in names if n not in desc]
        raise PlanFileError(f"{where}: devices.gripper lacks {', '.join(missing)}; give the gripper with --gripper")
    if all(n in desc for n in names):
        values = {n: desc[n] for n in names}
        for n in names:
            if n in ("name", "description", "source"):
                if not isinstance(values[n], str):
                    raise PlanFileError(f"{where}: devices.gripper.{n} must be a string, found {_json_kind(values[n])}")
                continue
            v = values[n]
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise PlanFileError(f"{where}: devices.gripper.{n} must be a number, found {_json_kind(v)} "
                                    "(or give the gripper with --gripper)")
            values[n] = float(v)
        try:
            rebuilt = Gripper(**values)
        except (TypeError, ValueError) as exc:
            raise PlanFileError(f"{where}: devices.gripper is not a valid gripper ({exc})") from None
        else:
            from ..devices import _check_relations

            for n, v in values.items():
                if isinstance(v, float) and not (math.isfinite(v) and v >= 0):
                    raise PlanFileError(f"{where}: devices.gripper.{n} is {v!r}; expected a finite size, force or "
                                        "coefficient ≥ 0 (or give the gripper with --gripper)")
            _check_relations(rebuilt, f"{where}: devices.gripper")
            return rebuilt
    name = desc.get("name")
    if not isinstance(name, str):
        raise PlanFileError(f"{where}: devices.gripper has no name; give the gripper with --gripper")
    return load_gripper(name)


def _matrix(pose: dict, key: str, where: str) -> np.ndarray:
    try:
        m = np.array(pose[key]["matrix"], dtype=float)
    except (KeyError, TypeError, ValueError):
        raise PlanFileError(f"{where}: no {key} matrix") from None
    if m.shape != (4, 4) or not np.isfinite(m).all():
        raise PlanFileError(f"{where}: {key} is not a finite 4×4 matrix")
    r = m[:3, :3]
    if not np.allclose(r.T @ r, np.eye(3), atol=1e-4) or np.linalg.det(r) < 0:
        raise PlanFileError(f"{where}: {key} is not a rigid motion (its rotation is not orthonormal)")
    return m


def _grasp(doc: dict, cand: dict, pose: dict, index: int, where: str) -> PlanGrasp:
    g2p = _matrix(pose, "gripper2part", where)
    opening = pose.get("opening_mm", cand.get("width_mm"))
    if not isinstance(opening, (int, float)) or not math.isfinite(opening) or opening <= 0:
        raise PlanFileError(f"{where}: no opening_mm")
    pre = pose.get("pre_opening_mm")
    needed = (pose.get("holding") or {}).get("force_needed_N") if isinstance(pose.get("holding"), dict) else None
    return PlanGrasp(candidate=int(cand["id"]), pose=index, gripper2part=g2p, opening=float(opening),
                     pre_opening=float(pre) if isinstance(pre, (int, float)) else None,
                     force_needed=float(needed) if isinstance(needed, (int, float)) else None,
                     faces=tuple(str(f) for f in cand.get("faces") or ()))


def plan_file_grasps(doc: dict, top: int = 1, where: str = "plan") -> list[PlanGrasp]:
    """The grasps to test, best first: the selected grip and pose, then the next best
    practical grips (their best pose)."""
    cands = {c.get("id"): c for c in doc.get("candidates", []) if isinstance(c, dict)}
    out: list[PlanGrasp] = []
    chosen = (doc.get("selection") or {}).get("grip") or {}
    cid = chosen.get("candidate")
    if cid is not None and isinstance(chosen.get("pose"), dict) and cid in cands:
        grip = cands[cid].get("grip") or {}
        poses = grip.get("poses") or []
        index = next((i for i, p in enumerate(poses) if p == chosen["pose"]), 0)
        out.append(_grasp(doc, cands[cid], chosen["pose"], index, f"{where}: selection.grip"))
    practical = [c for c in cands.values() if isinstance(c.get("grip"), dict) and c["grip"].get("practical") and c["grip"].get("poses")]
    from ..score import score_key

    def order(c):  # the selector's order (select.rank): score at its ranking precision, then id
        score = c.get("score")
        return (-score_key(score) if isinstance(score, (int, float)) and math.isfinite(score) else math.inf, c.get("id", 0))

    practical.sort(key=order)
    for c in practical:
        if len(out) >= top:
            break
        if any(g.candidate == c["id"] for g in out):
            continue
        out.append(_grasp(doc, c, c["grip"]["poses"][0], 0, f"{where}: candidate {c['id']}"))
    if not out:
        status = (doc.get("selection") or {}).get("status")
        raise PlanFileError(f"{where}: the plan has no grasp poses to test (selection status {status!r}: no practical grip "
                            "with a pose; plan with a gripper, --rest-on and without --no-geometry)")
    return out[:top]


def _check_opening(x: PlanGrasp, g, where: str) -> None:
    """The grasp's openings must be ones the gripper can make (a plan made for another
    gripper, or a damaged file, would start the fingers outside their travel)."""
    tol = 1e-3
    what = f"{where}: candidate {x.candidate}, pose {x.pose}"
    if not (g.min_opening - tol <= x.opening <= g.max_opening + tol):
        raise PlanFileError(f"{what}: the grasp closes to {x.opening:g} mm, outside {g.name}'s opening range "
                            f"{g.min_opening:g}–{g.max_opening:g} mm")
    if x.pre_opening is not None and not (math.isfinite(x.pre_opening) and x.opening - tol <= x.pre_opening <= g.max_opening + tol):
        raise PlanFileError(f"{what}: pre_opening_mm {x.pre_opening!r} is not between the grasp's opening "
                            f"({x.opening:g} mm) and {g.name}'s largest ({g.max_opening:g} mm)")


def _check_part(doc: dict, part, where: str) -> None:
    info = doc.get("part") or {}
    vol = info.get("volume_mm3")
    if isinstance(vol, (int, float)) and vol > 0:
        if abs(float(part.volume) - vol) > 1e-3 * max(vol, 1.0):
            raise PlanFileError(f"{where}: the plan was made for another part ({info.get('name')!r}, volume {vol:.6g} mm³); "
                                f"{part.source} has volume {part.volume:.6g} mm³ (same --units and --solid as for the plan?)")
    faces = (info.get("counts") or {}).get("faces")
    if isinstance(faces, int) and faces != part.counts.get("faces", faces):
        raise PlanFileError(f"{where}: the plan was made for a part with {faces} faces; {part.source} has {part.counts.get('faces')}")


def verify_plan_file(part_path, plan_path, *, top: int = 1, units: str | None = None, solid: int | None = None,
                     gripper=None, settings: SimSettings = DEFAULT_SETTINGS) -> tuple[list[VerifyResult], dict]:
    """Read PART and PLAN.json and simulate the plan's ``top`` best grasps.

    Returns the results and what was used (part, gripper, density, pose on the table)."""
    from ..readers import read_part
    from . import default_placement, require_sim, simulator

    require_sim()
    where = str(plan_path)
    doc = read_plan_file(plan_path)
    g = plan_gripper(doc, gripper, where)
    grasps = plan_file_grasps(doc, top, where)
    part = read_part(part_path, units=units, solid=solid)
    _check_part(doc, part, where)
    setup = doc.get("setup") or {}
    density = setup.get("density_kg_m3", 2700.0)  # (plan files have always written it)
    if isinstance(density, bool) or not isinstance(density, (int, float)) or not (0 < density <= 30000):
        raise PlanFileError(f"{where}: setup.density_kg_m3 must be a density in kg/m³ above 0 and at most 30000, "
                            f"found {_json_kind(density)}")
    placed = setup.get("part2world")
    if isinstance(placed, dict):
        part2world = _matrix(setup, "part2world", f"{where}: setup")
        rest = ",".join(setup.get("resting_faces") or []) or str(setup.get("rest_on"))
    else:
        placement = default_placement(part)
        part2world = np.asarray(placement.part2world)
        rest = f"{','.join(placement.faces) or placement.rest} (the most probable stable pose: the plan has none)"
    for x in grasps:
        _check_opening(x, g, where)
    sim = simulator(part, g, part2world, float(density), settings)
    results = [sim.run(x.gripper2part, opening=x.opening, pre_opening=x.pre_opening, candidate=x.candidate, pose=x.pose,
                       force_needed=x.force_needed, faces=x.faces or None) for x in grasps]
    info = {"part": part.name, "gripper": g.name, "density_kg_m3": float(density), "rests_on": rest,
            "collision_pieces": len(sim.pieces), "pieces_from": sim.pieces_source.replace(" (cache)", "")}
    return results, info
