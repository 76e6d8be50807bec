"""The plan as JSON, schema ``gripselect.plan/1`` (``gripselect/schema/plan-1.json``).

Lengths are millimetres (keys end in ``_mm``), areas mm², angles degrees.  Poses are
given as a 4×4 ``matrix``, a ``position`` and a ``quaternion_xyzw``.
"""

from __future__ import annotations

import json
import math
from importlib import resources
from typing import Any

import numpy as np

from .. import __version__
from ..constraints import Evaluation
from ..geometry import pose_dict

__all__ = ["SCHEMA_ID", "plan_to_dict", "part_to_dict", "dumps", "load_schema", "validate"]

SCHEMA_ID = "gripselect.plan/1"


def _r(x: float, digits: int = 6) -> float:
    x = float(x)
    if not math.isfinite(x):
        return None  # type: ignore[return-value]
    return round(x, digits) + 0.0  # no -0.0


def _vec(v) -> list[float]:
    return [_r(x) for x in np.asarray(v, dtype=float)]


def part_to_dict(part) -> dict:
    """The part's summary.  A part whose file names or colours its faces (STEP through
    XCAF) also has ``color`` (its solid's ``#rrggbb``, or null) and ``faces``: per face
    ``id`` (``fN``), ``name`` (the file's face name, or null) and ``color``."""
    s = part.summary()
    out = {
        "name": s["name"],
        "source": s["source"],
        "format": s["format"],
        "units": s["units"],
        "counts": s["counts"],
        "faces_by_kind": s["faces_by_kind"],
        "faces_by_surface": s["faces_by_surface"],
        "planar_faces": s["planar_faces"],
        "volume_mm3": _r(s["volume_mm3"]),
        "centroid_mm": _vec(s["centroid_mm"]),
        "bounds_mm": [_vec(b) for b in s["bounds_mm"]],
        "mass_exact": s["mass_exact"],
        "warnings": s["warnings"],
    }
    if part.meta.get("color") or any(f.cad_name or f.color for f in part.faces):
        out["color"] = part.meta.get("color")
        out["faces"] = [{"id": f.name, "name": f.cad_name, "color": f.color} for f in part.faces]
    return out


def faces_to_list(part) -> list[dict]:
    out = []
    for f in part.faces:
        d: dict[str, Any] = {
            "name": f.name,
            "kind": f.kind,
            "surface_type": f.surface_type,
            "surface": f.surface,
            "label": f.label,
            "area_mm2": _r(f.area),
            "centroid_mm": _vec(f.centroid),
            "loops": len(f.loops),
            "cad_name": f.cad_name,
            "color": f.color,
        }
        if f.normal is not None:
            d["normal"] = _vec(f.normal)
        if f.axis is not None:
            d["axis"] = _vec(f.axis)
            d["radius_mm"] = _r(f.radius)
            d["convex"] = f.convex
        out.append(d)
    return out


#: what an evaluation's ``status`` means, in words (terminal, HTML)
STATUS_TEXT = {
    "practical": "practical",
    "failed": "failed",
    "not_evaluated": "not evaluated (best-first stopped)",
}


def evaluation_status(e: Evaluation) -> str:
    """``practical``, ``failed`` (a filter failed) or ``not_evaluated`` (it passed the
    coarse filters, and best-first posing stopped before posing it: neither practical
    nor a failure)."""
    if e.failures:
        return "failed"
    if e.pending:
        return "not_evaluated"
    return "practical"


def _evaluation(e: Evaluation | None, score) -> dict | None:
    if e is None:
        return None
    out = {
        "device": e.device,
        "practical": e.practical,
        "status": evaluation_status(e),
        "failures": [f.to_dict() for f in e.failures],
        "checks": list(e.checks),
        "score": _r(score.value) if score is not None else None,
        "poses": [p.to_dict() for p in e.poses],
    }
    if e.details:
        out["details"] = _jsonable(e.details)
    return out


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        return _r(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def plan_to_dict(plan) -> dict:
    """The whole plan as plain JSON-able data, schema ``gripselect.plan/1``."""
    part = plan.part
    grips = {e.candidate: e for e in plan.grips} if plan.grips is not None else {}
    clamps = {e.candidate: e for e in plan.clamps} if plan.clamps is not None else {}
    cands = []
    for c in plan.candidates:
        gs = plan.grip_scores.get(c.id)
        cs = plan.clamp_scores.get(c.id)
        main = gs if plan.grips is not None else cs
        cands.append({
            "id": c.id,
            "faces": list(c.faces),
            "kind": c.kind,
            "label": c.label,
            "axis": _vec(c.axis),
            "width_mm": _r(c.width),
            "center_mm": _vec(c.center),
            "overlap_area_mm2": _r(c.overlap_area),
            "overlap_mm": [[_vec(p) for p in loop] for loop in c.overlap_loops()],
            "fill": _r(c.fill),
            "contact2part": pose_dict(c.contact2part),
            "score": _r(main.value) if main is not None else None,
            "score_breakdown": main.to_dict()["breakdown"] if main is not None else {},
            "grip": _evaluation(grips.get(c.id), gs) if plan.grips is not None else None,
            "clamp": _evaluation(clamps.get(c.id), cs) if plan.clamps is not None else None,
        })
    sel = plan.selection

    def chosen(cid, evals, pose_index):
        if cid is None:
            return {"candidate": None}
        out: dict[str, Any] = {"candidate": cid, "faces": list(plan.candidate(cid).faces)}
        e = evals.get(cid)
        if e is not None and pose_index is not None and e.poses:
            out["pose"] = e.poses[pose_index].to_dict()
        return out

    placement = plan.placement
    setup = plan.setup
    g, v = setup.gripper, setup.vise
    doc = {
        "schema": SCHEMA_ID,
        "gripselect_version": __version__,
        "part": part_to_dict(part),
        "devices": {
            "gripper": _jsonable(g.summary()) if g is not None else None,
            "vise": _jsonable(v.summary()) if v is not None else None,
        },
        "setup": {
            "rest_on": setup.rest_on,
            "expose": list(setup.expose),
            "table_normal": _vec(placement.up) if placement is not None else None,
            "resting_faces": list(placement.faces) if placement is not None else [],
            "rest_probability": _r(placement.probability) if placement is not None and placement.probability is not None else None,
            "stable_poses": [{"faces": list(sp.faces), "name": sp.label, "probability": _r(sp.probability),
                              "margin": _r(sp.margin), "planar": sp.planar, "down": _vec(sp.down)}
                             for sp in plan.stable_poses],
            "part2world": pose_dict(placement.part2world) if placement is not None else None,
            "material": setup.material,
            "density_kg_m3": _r(setup.density),
        },
        "tolerances": {
            "linear_mm": plan.tolerances.linear_mm,
            "angular_deg": plan.tolerances.angular_deg,
            "orientation_deg": plan.tolerances.orientation_deg,
            "area_mm2": plan.tolerances.area_mm2,
        },
        "scoring": plan.scoring,
        "candidates": cands,
        "selection": {
            "status": sel.status,
            "clamp": chosen(sel.clamp, clamps, sel.clamp_pose),
            "grip": chosen(sel.grip, grips, sel.grip_pose),
            "reasons": list(sel.reasons),
            "skipped": [{"candidate": cid, "reason": why} for cid, why in sel.skipped],
            "skipped_clamps": [{"candidate": cid, "reason": why} for cid, why in sel.skipped_clamps],
            "pick_grip": chosen(sel.pick_grip, grips, sel.pick_grip_pose),
            "suggestions": list(sel.suggestions),
        },
        "timings_s": {k: _r(v, 6) for k, v in plan.timings.items()},
        "notes": list(plan.notes),
    }
    return doc


def dumps(doc: dict) -> str:
    return json.dumps(doc, indent=2, allow_nan=False) + "\n"


def load_schema(name: str = "plan-1.json") -> dict:
    text = (resources.files("gripselect") / "schema" / name).read_text(encoding="utf-8")
    return json.loads(text)


def validate(doc: dict, name: str = "plan-1.json") -> None:
    """Raise jsonschema.ValidationError if ``doc`` does not follow the schema."""
    import jsonschema

    jsonschema.validate(doc, load_schema(name))
