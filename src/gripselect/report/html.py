"""See the plan: a self-contained 3-D HTML report and a still picture (PNG).

:func:`write_html` writes one HTML file that works offline: the plotly.js bundle, the
page's script and style and all the data are inlined, and a Content-Security-Policy
forbids the page any network request.  It shows

- the *grasp view*: the part (on the table, world frame, when its pose is known; else
  in the part frame) with its faces coloured by role (:data:`PALETTE`), the gripper's
  pads, fingers and palm at the selected grasp, the table, and axes in mm;
- the *clamp view*: the part standing in the vise at the selected clamp (vise frame),
  the jaws, parallels and bed, and the gripper at the hand-over pose;
- every candidate with its grip and clamp scores and failure codes; selecting one
  shows its poses (in both views), its score breakdown and its failure messages;
- the thesis' stage table, the selection's reasons, notes and (when given) the
  simulation's verification results.

:func:`write_png` draws the same two views with matplotlib (no browser needed).

Both render one *view model* (:func:`view_model`): plain data in mm, built here once,
so that the page and the picture show the same scene.  See ``docs/report.md``.
"""

from __future__ import annotations

import html as _html
import json
import math
from importlib import resources
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from ..errors import UsageError
from .jsonout import _jsonable  # the plan JSON's conversion (6 decimals, no NaN)

__all__ = ["PALETTE", "ROLES", "ROLE_LABELS", "view_model", "html_report", "write_html", "write_png", "face_roles"]

VIEW_SCHEMA = "gripselect.report-view/1"
#: the clamp views show the vise this far around the part: half the part's size, at
#: least this many mm (a small part stays the subject, not the jaws)
CLAMP_VIEW_MARGIN_MM = 10.0
CLAMP_VIEW_MARGIN_REL = 0.5
#: the picture's vise jaws are this opaque when they stand higher than the part (it shows
#: through the near one)
JAW_ALPHA = 0.3
#: camera elevation (°) of the clamp view when the part sits lower than the jaws' top
CLAMP_LOW_PART_ELEV = 70.0

#: Fixed colours (Okabe–Ito, colour-blind safe) for the part's faces by role, and muted,
#: low-saturation colours for the devices so that they never look like a role.
PALETTE: dict[str, str] = {
    "grip": "#009E73",  # bluish green: the selected grip's contact faces
    "clamp": "#0072B2",  # blue: the selected clamp's contact faces
    "exposed": "#D55E00",  # vermillion: faces of the entities the vise must leave exposed
    "other": "#C8C8C8",  # light grey: every other face
    "edge": "#3A3A3A",  # face boundaries
    "gripper": "#5B6270",  # fingers and palm (drawn translucent)
    "pad": "#2B2B2B",  # gripper pads
    "jaw": "#8A8F98",  # vise jaws
    "vise": "#B4AFA6",  # vise bed and parallels
    "table": "#EEEAE0",  # the table top (world z = 0)
    "patch": "#F0E442",  # yellow: the contact patches of the grasp shown, drawn on its faces
    "refused": "#CC79A7",  # reddish purple: the faces of the best refused candidate (nothing selected)
    "collision": "#E0002A",  # red: device bodies that collide at the hand-over
}

#: The face roles, in the grasp view's priority order.
ROLES: tuple[str, ...] = ("grip", "clamp", "exposed", "other")

#: colour names, for the picture's captions
PALETTE_NAMES = {"refused": "purple"}

ROLE_LABELS: dict[str, str] = {
    "grip": "grip faces",
    "clamp": "clamp faces",
    "exposed": "exposed entities",
    "other": "other faces",
}

#: Which role wins when a face has several: in the grasp view the grip's faces, in the
#: clamp view the clamp's faces and then the exposed ones (what the vise must leave free).
#: Exposed faces are also outlined in their colour in both views, whatever their fill.
PRIORITY: dict[str, tuple[str, ...]] = {
    "grasp": ("grip", "clamp", "exposed"),
    "clamp": ("clamp", "exposed", "grip"),
}

#: The 12 triangles of a box whose 8 corners are ordered as :meth:`Box.corners`
#: (index = 4·[x>0] + 2·[y>0] + [z>0]).
BOX_TRIANGLES: tuple[tuple[int, int, int], ...] = (
    (0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5),
    (0, 4, 5), (0, 5, 1), (2, 3, 7), (2, 7, 6),
    (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3),
)

_ASSETS = "report/assets"


# -- small helpers ---------------------------------------------------------------------------------


def _f(x: float, digits: int = 4):
    x = float(x)
    if not math.isfinite(x):
        return None
    return round(x, digits) + 0.0


def _mat(m) -> list[list[float]]:
    return [[_f(x, 6) for x in row] for row in np.asarray(m, dtype=float)]


def _pts(a, digits: int = 4) -> list:
    a = np.asarray(a, dtype=float)
    return np.round(a, digits).tolist() if np.all(np.isfinite(a)) else [[_f(x, digits) for x in row] for row in a]


def _transform(m, points) -> np.ndarray:
    m = np.asarray(m, dtype=float)
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    return p @ m[:3, :3].T + m[:3, 3]


def _asset(name: str) -> str:
    return (resources.files("gripselect") / _ASSETS / name).read_text(encoding="utf-8")


def _script_json(doc) -> str:
    """JSON safe to inline in a <script type="application/json"> element."""
    text = json.dumps(doc, separators=(",", ":"), allow_nan=False)
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def _esc(x) -> str:
    return _html.escape(str(x), quote=True)


# -- roles -----------------------------------------------------------------------------------------


def face_roles(plan, view: str = "grasp", grip: int | None = None, clamp: int | None = None) -> list[str]:
    """The role of every face (in ``plan.part.faces`` order) for one view.

    grip, clamp : the candidates shown (default: the plan's selection).  A face can have
    several roles; :data:`PRIORITY` decides per view.
    """
    from ..constraints import exposed_faces

    sel = plan.selection
    grip = sel.grip if grip is None else grip
    clamp = sel.clamp if clamp is None else clamp
    sets = {
        "grip": set(plan.candidate(grip).faces) if grip is not None else set(),
        "clamp": set(plan.candidate(clamp).faces) if clamp is not None else set(),
        "exposed": set(exposed_faces(plan.part, plan.setup.expose)),
    }
    out = []
    for f in plan.part.faces:
        role = next((r for r in PRIORITY[view] if f.name in sets[r]), "other")
        out.append(role)
    return out


# -- geometry of the view --------------------------------------------------------------------------


def _feature_edges(part) -> tuple[np.ndarray, np.ndarray]:
    """Face boundaries of the mesh: (k, 2, 3) segment end points (part frame, mm, pushed
    slightly outwards so that lines are not hidden in the faces) and (k, 2) the indices of
    the faces on either side (-1 for an open boundary)."""
    v = np.asarray(part.vertices, dtype=float)
    t = np.asarray(part.triangles, dtype=np.int64)
    tf = np.asarray(part.triangle_face, dtype=np.int64)
    if len(t) == 0:
        return np.zeros((0, 2, 3)), np.zeros((0, 2), dtype=np.int64)
    size = float(max(np.ptp(v, axis=0).max(), 1e-9))
    # weld coincident vertices (meshes often repeat them per face)
    key = np.round(v / (size * 1e-7)).astype(np.int64)
    _, weld = np.unique(key, axis=0, return_inverse=True)
    weld = weld.reshape(-1)
    tri = v[t]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    lengths = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.divide(normals, lengths, out=np.zeros_like(normals), where=lengths > 0)
    half = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    face = np.tile(tf, 3)
    nrm = np.tile(normals, (3, 1))
    welded = np.sort(weld[half], axis=1)
    uniq, first, inv, count = np.unique(welded, axis=0, return_index=True, return_inverse=True, return_counts=True)
    inv = inv.reshape(-1)
    fmin = np.full(len(uniq), np.iinfo(np.int64).max)
    fmax = np.full(len(uniq), -1)
    np.minimum.at(fmin, inv, face)
    np.maximum.at(fmax, inv, face)
    nsum = np.zeros((len(uniq), 3))
    np.add.at(nsum, inv, nrm)
    keep = (fmin != fmax) | (count == 1)
    idx = np.flatnonzero(keep)
    ends = v[half[first[idx]]]  # (k, 2, 3)
    n = nsum[idx]
    nl = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.divide(n, nl, out=np.zeros_like(n), where=nl > 0)
    ends = ends + n[:, None, :] * (size * 0.003)
    faces = np.stack([fmin[idx], np.where(count[idx] == 1, -1, fmax[idx])], axis=1)
    return ends, faces


def _label_points(part) -> np.ndarray:
    """(n_faces, 3) part frame: where to print each face's name (on the face, just outside)."""
    v = np.asarray(part.vertices, dtype=float)
    size = float(max(np.ptp(v, axis=0).max(), 1e-9))
    out = np.zeros((len(part.faces), 3))
    tris = v[np.asarray(part.triangles)]
    centres = tris.mean(axis=1)
    for f, idx in zip(part.faces, part.face_triangles):
        if f.kind == "plane" and f.normal is not None:
            out[f.index] = np.asarray(f.centroid) + np.asarray(f.normal) * size * 0.06
            continue
        if len(idx) == 0:
            out[f.index] = np.asarray(f.centroid)
            continue
        c = centres[idx]
        k = int(np.argmin(np.linalg.norm(c - np.asarray(f.centroid), axis=1)))
        tri = tris[idx[k]]
        n = np.cross(tri[1] - tri[0], tri[2] - tri[0])
        nl = np.linalg.norm(n)
        out[f.index] = c[k] + (n / nl * size * 0.06 if nl > 0 else 0.0)
    return out


def _boxes(boxes) -> list[list]:
    return [[b.name, *[_f(x) for x in b.center], *[_f(x) for x in b.size]] for b in boxes]


def _score(scores, cid):
    s = scores.get(cid) if scores else None
    return None if s is None else _f(s.value, 6)


def _breakdown(scores, cid) -> dict:
    s = scores.get(cid) if scores else None
    return {} if s is None else _jsonable(dict(s.breakdown))


#: How much each role's visible fraction counts when choosing a view's camera.
CAMERA_WEIGHTS: dict[str, dict[str, float]] = {
    "grasp": {"grip": 1.0, "exposed": 0.8, "clamp": 0.6, "other": 0.1},
    "clamp": {"clamp": 1.0, "exposed": 0.9, "grip": 0.6, "other": 0.1},
}


def _elevated(cam: dict, elev: float) -> dict:
    """The camera ``cam`` (same azimuth) raised to ``elev`` degrees."""
    e, a = math.radians(elev), math.radians(cam["azim"])
    d = np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])
    return {"azim": cam["azim"], "elev": elev, "dir": [_f(x, 6) for x in d]}


def _camera(normals: np.ndarray, areas: np.ndarray, roles: np.ndarray, above: bool, which: str) -> dict:
    """A view direction that shows as much as possible of each role's faces.

    Scores 16 oblique directions (8 azimuths 30° off the axes × 2 elevations; from
    above only when the part is on the table or in the vise) by the visible fraction of
    each role present, weighted by :data:`CAMERA_WEIGHTS` (occlusion ignored), and
    returns the best: ``azim``, ``elev`` (deg) and the unit ``dir`` (towards the
    camera).  Ties go to the first (azimuth -60°, elevation 25°)."""
    best = None
    weights = CAMERA_WEIGHTS[which]
    present = [r for r in ROLES if np.any(roles == r)]
    elevations = (25.0, 40.0) if above else (25.0, -25.0)
    for elev in elevations:
        for azim in (-60.0, -120.0, 60.0, 120.0, -30.0, -150.0, 30.0, 150.0):
            e, a = math.radians(elev), math.radians(azim)
            d = np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])
            seen = areas * np.clip(normals @ d, 0.0, None)
            score = 0.0
            for r in present:
                m = roles == r
                total = float(areas[m].sum())
                score += weights[r] * float(seen[m].sum()) / total if total > 0 else 0.0
            if best is None or score > best[0] + 1e-9:
                best = (score, azim, elev, d)
    _, azim, elev, d = best
    return {"azim": azim, "elev": elev, "dir": [_f(x, 6) for x in d]}


def _triangle_geometry(part, part2scene):
    v = _transform(part2scene, part.vertices)
    tri = v[np.asarray(part.triangles)]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area2 = np.linalg.norm(n, axis=1)
    normals = np.divide(n, area2[:, None], out=np.zeros_like(n), where=area2[:, None] > 0)
    return normals, area2 / 2


def _patches(cand, pose, part, gripper) -> tuple[list, list]:
    """The contact patches of a grasp pose on the part (part frame, mm): for each of the
    candidate's two faces ``{"face", "area_mm2", "tris": (k·3, 3) points}``; and where
    to print each face's name and contact area: on the face plane, beside its pad
    (clear of it, along the pad's width)."""
    import shapely
    from shapely.geometry import MultiPolygon, Polygon

    c2p = np.asarray(cand.contact2part, dtype=float)
    g2p = np.asarray(pose.gripper2part, dtype=float)
    out, labels = [], []
    size = float(max(np.ptp(np.asarray(part.vertices), axis=0).max(), 1e-9))
    for side, patch in enumerate(pose.patches):
        sign = 1.0 if side == 0 else -1.0  # face 0 lies at +width/2 of the contact frame
        tris = []
        area = 0.0
        if patch is not None and not patch.is_empty:
            area = float(patch.area)
            polys = list(patch.geoms) if isinstance(patch, MultiPolygon) else [patch] if isinstance(patch, Polygon) else []
            for poly in polys:
                for t in shapely.constrained_delaunay_triangles(poly).geoms:
                    xz = np.asarray(t.exterior.coords)[:3]
                    # a hair outside the face, so that the patch is drawn over it
                    pts = np.column_stack([xz[:, 0], np.full(3, sign * (cand.width / 2 + size * 0.002)), xz[:, 1]])
                    tris.extend(_transform(c2p, pts).tolist())
        out.append({"face": cand.faces[side], "area_mm2": _f(area, 3), "tris": _pts(tris) if tris else []})
        reach = (gripper.pad_width / 2 + max(0.08 * size, 3.0)) if gripper is not None else 0.1 * size
        p = np.array([reach, sign * (cand.width / 2 + size * 0.01), 0.0])
        labels.append([_f(x) for x in _transform(g2p, p)[0]])
    return out, labels


def view_model(plan, verification: Sequence | None = None) -> dict:
    """The scene and the tables as plain JSON-able data (mm, 4×4 frames as nested lists).

    Keys: ``part`` (vertices in the part frame, triangles, the face of each triangle,
    face names, face-boundary segments, label points), ``exposed`` (face → entities),
    ``grasp_frame`` (``world`` or ``part``), ``part2scene``, ``table`` (x/y extent of
    the table top, or None), ``candidates`` (per candidate: grip and clamp scores, codes
    and poses, and the device boxes at its width), ``selection``, ``cameras``,
    ``palette``.
    """
    from ..collision import gripper_boxes, vise_boxes
    from ..constraints import exposed_faces

    part = plan.part
    setup = plan.setup
    gripper, vise = setup.gripper, setup.vise
    placement = plan.placement
    part2scene = np.asarray(placement.part2world, dtype=float) if placement is not None else np.eye(4)
    edges, edge_faces = _feature_edges(part)
    labels = _label_points(part)
    exposed = exposed_faces(part, setup.expose)

    table = None
    if placement is not None:
        w = _transform(part2scene, part.vertices)
        lo, hi = w.min(axis=0), w.max(axis=0)
        size = float(max(np.ptp(w, axis=0).max(), 1.0))
        margin = max(0.4 * size, 30.0)
        table = {"x": [_f(lo[0] - margin), _f(hi[0] + margin)], "y": [_f(lo[1] - margin), _f(hi[1] + margin)]}

    from .jsonout import evaluation_status
    from .table import best_first

    rank = {c.id: k for k, c in enumerate(best_first(plan))}
    cands = []
    for c in plan.candidates:
        entry: dict[str, Any] = {"id": c.id, "faces": list(c.faces), "kind": c.kind, "width": _f(c.width),
                                 "rank": rank[c.id]}
        if plan.grips is not None:
            e = plan.grips[c.id - 1]
            poses = []
            for p in e.poses:
                g2p = np.asarray(p.gripper2part, dtype=float)
                patches, patch_labels = _patches(c, p, part, gripper)
                poses.append({
                    "gripper2part": _mat(g2p),
                    "gripper2scene": _mat(part2scene @ g2p),
                    "approach_deg": _f(p.approach_deg, 3),
                    "opening_mm": _f(p.opening, 3),
                    "quality": _f(p.quality, 6),
                    "patches": patches,
                    "labels": patch_labels,
                })
            entry["grip"] = {"practical": e.practical, "status": evaluation_status(e), "codes": list(e.codes),
                             "score": _score(plan.grip_scores, c.id),
                             "breakdown": _breakdown(plan.grip_scores, c.id), "poses": poses}
            if poses:
                entry["gripper_boxes"] = _boxes(gripper_boxes(gripper, c.width))
        else:
            entry["grip"] = None
        if plan.clamps is not None:
            e = plan.clamps[c.id - 1]
            poses = [{"part2vise": _mat(p.part2vise), "support": list(p.support), "depth_mm": _f(p.depth, 3),
                      "quality": _f(p.quality, 6)} for p in e.poses]
            entry["clamp"] = {"practical": e.practical, "status": evaluation_status(e), "codes": list(e.codes),
                              "score": _score(plan.clamp_scores, c.id),
                              "breakdown": _breakdown(plan.clamp_scores, c.id), "poses": poses}
            if poses:
                entry["vise_boxes"] = _boxes(vise_boxes(vise, c.width))
        else:
            entry["clamp"] = None
        cands.append(entry)

    sel = plan.selection
    from ..summary import best_refused_of_plan

    def refused(side: str, chosen) -> dict | None:
        # a device with nothing practical: the candidate that came closest, and why not (a
        # device whose practical candidates were left out by the other's choice has none)
        evals = plan.grips if side == "grip" else plan.clamps
        if chosen is not None or evals is None or any(e.practical for e in evals):
            return None
        return best_refused_of_plan(plan, side)

    selection = {
        "status": sel.status, "grip": sel.grip, "clamp": sel.clamp,
        "grip_pose": sel.grip_pose, "clamp_pose": sel.clamp_pose, "reasons": list(sel.reasons),
        "refused": {"grip": refused("grip", sel.grip), "clamp": refused("clamp", sel.clamp)},
    }
    # initial cameras: show each role present as much as possible
    normals, areas = _triangle_geometry(part, part2scene)
    tri_face = np.asarray(part.triangle_face)
    roles = np.array(face_roles(plan, "grasp"), dtype=object)
    cameras = {"grasp": _camera(normals, areas, roles[tri_face] if len(tri_face) else np.array([]),
                                above=placement is not None, which="grasp")}
    if sel.clamp is not None and plan.clamps is not None and plan.clamps[sel.clamp - 1].poses:
        p2v = plan.clamps[sel.clamp - 1].poses[sel.clamp_pose or 0].part2vise
        n2, a2 = _triangle_geometry(part, p2v)
        r2 = np.array(face_roles(plan, "clamp"), dtype=object)
        cameras["clamp"] = _camera(n2, a2, r2[tri_face] if len(tri_face) else np.array([]), above=True, which="clamp")
        top = float(_transform(np.asarray(p2v), np.asarray(part.vertices, dtype=float))[:, 2].max())
        if top < plan.setup.vise.grip_band:  # the part sits lower than the jaws: look down into the gap
            cameras["clamp"] = _elevated(cameras["clamp"], CLAMP_LOW_PART_ELEV)
    else:
        cameras["clamp"] = {"azim": -45.0, "elev": 30.0, "dir": [0.612372, -0.612372, 0.5]}

    view = {
        "schema": VIEW_SCHEMA,
        "palette": dict(PALETTE),
        "role_labels": dict(ROLE_LABELS),
        "priority": {k: list(v) for k, v in PRIORITY.items()},
        "box_triangles": [list(t) for t in BOX_TRIANGLES],
        "part": {
            "name": part.name,
            "units": part.units,
            "vertices": _pts(part.vertices),
            "triangles": np.asarray(part.triangles, dtype=np.int64).tolist(),
            "triangle_face": np.asarray(part.triangle_face, dtype=np.int64).tolist(),
            "faces": [f.name for f in part.faces],
            "face_kinds": [f.kind for f in part.faces],
            "edges": _pts(edges.reshape(-1, 6)) if len(edges) else [],
            "edge_faces": edge_faces.tolist(),
            "label_points": _pts(labels),
            # the file's face colours (#rrggbb or null), or null when it gives none: the
            # page offers them instead of the role colours
            "face_colors": [f.color for f in part.faces] if any(f.color for f in part.faces) else None,
        },
        "exposed": {k: list(v) for k, v in exposed.items()},
        "expose": list(setup.expose),
        "grasp_frame": "world" if placement is not None else "part",
        "part2scene": _mat(part2scene),
        "table": table,
        "gripper": gripper.name if gripper is not None else None,
        "vise": vise.name if vise is not None else None,
        "candidates": cands,
        "selection": selection,
        "cameras": cameras,
        "verification": [_jsonable(v.to_dict()) for v in verification] if verification else None,
    }
    return view


# -- the page --------------------------------------------------------------------------------------


def _fmt(x, digits: int = 4) -> str:
    if x is None:
        return "–"
    if isinstance(x, float):
        return f"{x:.{digits}g}"
    return str(x)


def _stage_html(plan) -> str:
    from .table import stage_rows

    rows = "".join(f"<tr><th>{_esc(op)}</th><td>{_esc(text)}</td></tr>" for op, text in stage_rows(plan))
    name = _esc(plan.part.name.upper() or "PART")
    return f'<table class="stages"><thead><tr><th>OPERATION</th><th>{name}</th></tr></thead><tbody>{rows}</tbody></table>'


def _codes_html(e) -> str:
    """The evaluation's failure codes (each with its messages as a tooltip), ok, or not
    evaluated (best-first posing stopped before it: not a failure)."""
    from .jsonout import STATUS_TEXT

    if e is None:
        return '<span class="dim">–</span>'
    if e.practical:
        return '<span class="ok">ok</span>'
    if e.pending:
        return f'<span class="unposed" title="passed the coarse filters; never posed">{STATUS_TEXT["not_evaluated"]}</span>'
    out = []
    for code in e.codes:
        why = "; ".join(f.message for f in e.failures if f.code == code)
        out.append(f'<span class="code" title="{_esc(why)}">{_esc(code)}</span>')
    return " ".join(out)


def _candidates_html(plan) -> str:
    """The candidate table, best first, with a filter by status and code; every column
    sorts (report.js).  Rows carry their sort keys and statuses as data attributes."""
    from .jsonout import evaluation_status
    from .table import best_first

    sel = plan.selection
    cols = [("rank", "#", "num"), ("id", "id", "num"), ("faces", "faces", "text"), ("kind", "kind", "text"),
            ("width", "width mm", "num"), ("grip-score", "grip score", "num"), ("grip", "grip", "text"),
            ("clamp-score", "clamp score", "num"), ("clamp", "clamp", "text")]
    head = "<tr>" + "".join(f'<th data-sort="{k}" data-type="{t}" tabindex="0" title="sort by {_esc(label)}">{_esc(label)}</th>'
                            for k, label, t in cols) + "</tr>"
    rows = []
    codes: dict[str, None] = {}
    for rank, c in enumerate(best_first(plan), 1):
        g = plan.grips[c.id - 1] if plan.grips is not None else None
        k = plan.clamps[c.id - 1] if plan.clamps is not None else None
        tags = []
        cls = []
        if c.id == sel.grip:
            tags.append('<span class="tag grip">grip</span>')
            cls.append("sel-grip")
        if c.id == sel.clamp:
            tags.append('<span class="tag clamp">clamp</span>')
            cls.append("sel-clamp")
        gs = plan.grip_scores.get(c.id) if g is not None else None
        ks = plan.clamp_scores.get(c.id) if k is not None else None
        row_codes = [*(g.codes if g is not None else ()), *(k.codes if k is not None else ())]
        codes.update(dict.fromkeys(row_codes))
        gst = evaluation_status(g) if g is not None else ""
        kst = evaluation_status(k) if k is not None else ""

        def score(s, e):
            if s is None or e is None:
                return "", "–"
            if e.pending:
                return "", "–"
            return f"{s.value:.6g}", _fmt(s.value)

        gkey, gtext = score(gs, g)
        kkey, ktext = score(ks, k)
        pick_g = (f'<button type="button" class="pick" data-role="grip" data-cid="{c.id}" title="show #{c.id} as the grip, '
                  f'with the selected clamp">grip ▸</button>') if g is not None else ""
        pick_k = (f'<button type="button" class="pick" data-role="clamp" data-cid="{c.id}" title="show #{c.id} as the clamp, '
                  f'with the selected grip">clamp ▸</button>') if k is not None else ""
        rows.append(
            f'<tr class="cand {" ".join(cls)}" data-cid="{c.id}" data-rank="{rank}" data-id="{c.id}" '
            f'data-faces="{_esc(c.faces[0])} {_esc(c.faces[1])}" data-kind="{_esc(c.kind)}" data-width="{c.width:.6g}" '
            f'data-grip-score="{gkey}" data-clamp-score="{kkey}" data-grip="{gst}" data-clamp="{kst}" '
            f'data-codes="{_esc(" ".join(row_codes))}" tabindex="0">'
            f'<td class="num">{rank}</td><td class="num">{c.id}</td>'
            f'<td>{_esc(c.faces[0])} &amp; {_esc(c.faces[1])} {"".join(tags)}</td>'
            f"<td>{_esc(c.kind)}</td><td class=\"num\">{c.width:.3f}</td>"
            f'<td class="num">{gtext}</td><td>{_codes_html(g)} {pick_g}</td>'
            f'<td class="num">{ktext}</td><td>{_codes_html(k)} {pick_k}</td></tr>')
    if not rows:
        rows.append('<tr><td colspan="9" class="dim">no candidate: the part has no pair of opposed contact faces</td></tr>')
    status_opts = "".join(f'<option value="{v}">{t}</option>' for v, t in (
        ("", "any status"), ("practical", "practical"), ("failed", "failed"), ("not_evaluated", "not evaluated (best-first stopped)")))
    code_opts = '<option value="">any code</option>' + "".join(f'<option value="{_esc(x)}">{_esc(x)}</option>' for x in codes)
    filt = (f'<div class="filter">filter: <select id="gs-filter-status" aria-label="status">{status_opts}</select> '
            f'<select id="gs-filter-code" aria-label="failure code">{code_opts}</select> '
            f'<span id="gs-filter-count" class="dim"></span></div>')
    return filt + f'<table class="cands" id="gs-cands"><thead>{head}</thead><tbody>{"".join(rows)}</tbody></table>'


_VERIFY_KEYS = ("candidate", "held", "slip_mm", "rotation_deg", "reason")


def _verification_html(verification) -> str:
    if not verification:
        return ""
    docs = [v.to_dict() for v in verification]
    keys = list(_VERIFY_KEYS) + [k for d in docs for k in d if k not in _VERIFY_KEYS and not isinstance(d[k], (dict, list))]
    keys = list(dict.fromkeys(keys))
    head = "".join(f"<th>{_esc(k)}</th>" for k in keys)
    body = []
    for d in docs:
        cells = []
        for k in keys:
            x = d.get(k)
            if isinstance(x, bool):
                cells.append(f'<td><span class="{"ok" if x else "code"}">{"yes" if x else "no"}</span></td>')
            elif isinstance(x, float):
                cells.append(f'<td class="num">{x:.4g}</td>')
            else:
                cells.append(f"<td>{_esc('–' if x is None else x)}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return ('<section id="verification"><h2>Verification (simulated lift and shake)</h2>'
            f'<table class="verify"><thead><tr>{head}</tr></thead><tbody>{"".join(body)}</tbody></table></section>')


def _legend_html() -> str:
    items = [(PALETTE[r], ROLE_LABELS[r]) for r in ROLES]
    items += [(PALETTE["pad"], "gripper pads"), (PALETTE["gripper"], "fingers, palm"), (PALETTE["jaw"], "vise jaws"),
              (PALETTE["vise"], "vise bed, parallels"), (PALETTE["table"], "table"),
              (PALETTE["patch"], "contact patches"), (PALETTE["collision"], "colliding at the hand-over"),
              (PALETTE["refused"], "best refused candidate (nothing selected)")]
    return "".join(f'<span class="swatch"><i style="background:{c}"></i>{_esc(t)}</span>' for c, t in items)


def _summary_html(plan) -> str:
    sel = plan.selection
    setup = plan.setup

    def cand(cid):
        if cid is None:
            return "none"
        c = plan.candidate(cid)
        return f"#{cid} ({_esc(c.faces[0])} &amp; {_esc(c.faces[1])}, {c.width:.2f} mm)"

    rest = setup.rest_on or "not given"
    if plan.placement is not None and plan.placement.faces:
        rest += f" (on {', '.join(plan.placement.faces)})"
    items = [
        ("status", f'<b class="status-{_esc(sel.status)}">{_esc(sel.status)}</b>'),
        ("clamp", cand(sel.clamp) if plan.clamps is not None else "no vise"),
        ("grip", cand(sel.grip) if plan.grips is not None else "no gripper"),
        ("gripper", _esc(setup.gripper.name) if setup.gripper is not None else "–"),
        ("vise", _esc(setup.vise.name) if setup.vise is not None else "–"),
        ("rests on", _esc(rest)),
        ("exposed", _esc(", ".join(setup.expose)) or "–"),
        ("scoring", _esc(plan.scoring)),
        ("units", f"mm (source: {_esc(plan.part.units)})"),
    ]
    return "".join(f"<div><dt>{k}</dt><dd>{v}</dd></div>" for k, v in items)


def _file_colors_html(plan) -> str:
    """The option to colour the part with its file's face colours (STEP), when it has them."""
    if not any(f.color for f in plan.part.faces):
        return ""
    return ('<label class="ctl" id="gs-file-colors-label"><input type="checkbox" id="gs-file-colors"> '
            "the file's colours</label>")


def html_report(plan, verification: Sequence | None = None) -> str:
    """The whole report as one HTML document (str), with everything inlined.

    Raises MissingExtraError without plotly (``install gripselect[report] for the HTML report``).
    """
    from ..extras import require

    require("plotly.offline", "report", "the HTML report")
    from .. import __version__
    from .jsonout import plan_to_dict

    view = view_model(plan, verification)
    doc = plan_to_dict(plan)
    if verification:
        doc["verification"] = [_jsonable(v.to_dict()) for v in verification]
    sel = plan.selection
    notes = list(plan.notes) + [f"reader: {w}" for w in plan.part.warnings]
    reasons = "".join(f"<li>{_esc(r)}</li>" for r in sel.reasons)
    reasons += "".join(f"<li>skipped #{cid}: {_esc(why)}</li>" for cid, why in sel.skipped)
    notes_html = "".join(f"<li>{_esc(n)}</li>" for n in notes)
    grasp_title = "On the table (world frame, table top z = 0)" if plan.placement is not None else \
        "The part (part frame: its pose on the table is not known)"
    plotly_js = inline_plotly()
    return f"""{page_head(f"gripselect: {plan.part.name}", _asset("report.css"))}
<body>
<header>
<h1>gripselect: <span class="part-name">{_esc(plan.part.name)}</span></h1>
<dl class="summary">{_summary_html(plan)}</dl>
<div class="legend" id="gs-legend">{_legend_html()}</div>
</header>
<main>
<section class="views">
<figure class="view" id="gs-view-grasp">
<figcaption><b>Grasp</b> · {_esc(grasp_title)}
<span class="ctl"><span id="gs-grip-label"></span> <select id="gs-grip-pose" aria-label="grasp pose"></select></span></figcaption>
<div class="plot" id="gs-grasp"></div>
</figure>
<figure class="view" id="gs-view-clamp">
<figcaption><b>Clamp</b> · In the vise (vise frame, floor z = 0), with the gripper at the hand-over
<span class="ctl"><span id="gs-clamp-label"></span> <select id="gs-clamp-pose" aria-label="clamp pose"></select></span></figcaption>
<div class="plot" id="gs-clamp"></div>
</figure>
</section>
<section id="inspect">
<h2>Showing <span id="gs-showing"></span> <button type="button" id="gs-reset">show the selection</button>
{_file_colors_html(plan)}</h2>
<div id="gs-details" class="details"></div>
</section>
<section id="candidates">
<h2>Candidates <small>(best first; click a row or “grip ▸” to see it as the grip with the selected clamp, “clamp ▸” as the clamp with the selected grip; click a heading to sort)</small></h2>
<div class="scroll">{_candidates_html(plan)}</div>
</section>
<section id="stages">
<h2>Stages</h2>
{_stage_html(plan)}
<h3>Selection</h3><ul>{reasons or "<li>–</li>"}</ul>
{f"<h3>Notes</h3><ul>{notes_html}</ul>" if notes_html else ""}
</section>
{_verification_html(verification)}
</main>
<footer>gripselect {_esc(__version__)} · schema {_esc(doc.get("schema", ""))} · lengths in mm · drawn with plotly.js (inlined; this file makes no network request)</footer>
<script type="application/json" id="gs-view-data">{_script_json(view)}</script>
<script type="application/json" id="gs-plan-data">{_script_json(doc)}</script>
<script>{plotly_js}</script>
<script>{_asset("report.js")}</script>
</body>
</html>
"""


def _write_bytes(path: Path, data: bytes) -> Path:
    from ..gate import write_output

    # never into a pipe nobody reads (that would block for ever), a folder or a link loop
    return write_output(path, data, "report", UsageError)


def write_html(plan, path, *, verification: Sequence | None = None) -> Path:
    """Write the self-contained HTML report of ``plan`` to ``path``; returns the path."""
    return _write_bytes(Path(path), html_report(plan, verification).encode("utf-8"))


# -- the picture -----------------------------------------------------------------------------------


def _box_polys(boxes: Iterable[Sequence], box2scene) -> list[np.ndarray]:
    """The 6 quads (4, 3) of each box [name, cx, cy, cz, sx, sy, sz] in the scene frame."""
    quads = ((0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3))
    signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], dtype=float)
    out = []
    for b in boxes:
        c = np.asarray(b[1:4], dtype=float)
        s = np.asarray(b[4:7], dtype=float)
        corners = _transform(box2scene, c + signs * s / 2)
        out.extend(corners[list(q)] for q in quads)
    return out


def _subdivide_quad(q: np.ndarray, step: float) -> list[np.ndarray]:
    """Split a planar quad (4, 3) into a grid of quads no longer than ``step`` (for the
    painter's algorithm)."""
    nu = max(1, min(24, int(math.ceil(np.linalg.norm(q[1] - q[0]) / step))))
    nv = max(1, min(24, int(math.ceil(np.linalg.norm(q[3] - q[0]) / step))))
    out = []
    for i in range(nu):
        for j in range(nv):
            u0, u1, v0, v1 = i / nu, (i + 1) / nu, j / nv, (j + 1) / nv

            def at(u, v):
                return (1 - u) * (1 - v) * q[0] + u * (1 - v) * q[1] + u * v * q[2] + (1 - u) * v * q[3]

            out.append(np.array([at(u0, v0), at(u1, v0), at(u1, v1), at(u0, v1)]))
    return out


def _subdivide_triangles(tri: np.ndarray, ids: np.ndarray, step: float, limit: int = 40000):
    """Split triangles (m, 3, 3) 4-ways until their longest edge is below ``step``
    (or there would be more than ``limit``)."""
    for _ in range(6):
        e = np.max(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2), axis=1)
        big = e > step
        if not np.any(big) or len(tri) + 3 * int(big.sum()) > limit:
            break
        t = tri[big]
        a, b, c = t[:, 0], t[:, 1], t[:, 2]
        ab, bc, ca = (a + b) / 2, (b + c) / 2, (c + a) / 2
        new = np.concatenate([np.stack(x, axis=1) for x in ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])
        tri = np.concatenate([tri[~big], new])
        ids = np.concatenate([ids[~big], np.tile(ids[big], 4)])
    return tri, ids


def _rgb(hex_colour: str) -> np.ndarray:
    h = hex_colour.lstrip("#")
    return np.array([int(h[i:i + 2], 16) / 255 for i in (0, 2, 4)])


def _shade(rgb: np.ndarray, normal: np.ndarray, light: np.ndarray) -> np.ndarray:
    """Lambert shading that keeps the hue: 65 % ambient + 35 % diffuse (two-sided)."""
    n = np.linalg.norm(normal)
    k = abs(float(normal @ light)) / n if n > 0 else 0.0
    return np.clip(rgb * (0.65 + 0.35 * k), 0, 1)


def _box_triangles(boxes, box2scene) -> np.ndarray:
    """(12·n, 3, 3): the triangles of boxes [name, cx, cy, cz, sx, sy, sz] in the scene frame."""
    signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], dtype=float)
    out = []
    for b in boxes:
        corners = _transform(box2scene, np.asarray(b[1:4], dtype=float) + signs * np.asarray(b[4:7], dtype=float) / 2)
        out.append(corners[np.asarray(BOX_TRIANGLES)])
    return np.concatenate(out) if out else np.zeros((0, 3, 3))


def _scene(view: dict, which: str, d: np.ndarray) -> dict | None:
    """One view of the picture, seen along -``d`` (unit, pointing at the camera), in the
    view's frame (mm).  None when the view has nothing to show.  Keys:

    polys : [(points (k, 3), rgb, alpha, normal, layer, depth shift (3,) or 0)]; layer 0 is what lies at or
        below the floor (table, vise bed, parallels: the camera is above it, so it hides
        nothing), layer 1 the part, pads and jaws, layer 2 the translucent fingers and
        palm (and jaws higher than the part), drawn over everything (an x-ray view).  Opaque closed
        solids lose their back faces.
    segs : [(ends (2, 3), rgb, thick, (face a, face b))] the face boundaries.
    labels : [(point (3,), text)] names of the faces that have a role.
    occluders : (m, 3, 3) opaque triangles (part, pads, jaws), for hidden lines.
    size : the part's size (mm).
    """
    P = view["part"]
    pal = view["palette"]
    sel = view["selection"]
    cands = {c["id"]: c for c in view["candidates"]}
    verts = np.asarray(P["vertices"], dtype=float).reshape(-1, 3)
    tris_idx = np.asarray(P["triangles"], dtype=np.int64).reshape(-1, 3)
    tface = np.asarray(P["triangle_face"], dtype=np.int64)
    grip = cands.get(sel["grip"])
    clamp = cands.get(sel["clamp"])
    refused = sel.get("refused") or {}
    # nothing selected: the faces of the best refused candidate (the PNG says why)
    shown_refused = [r for r in (refused.get("grip"), refused.get("clamp")) if r]
    sets = {"grip": set(grip["faces"]) if grip else set(), "clamp": set(clamp["faces"]) if clamp else set(),
            "exposed": set(view["exposed"]), "refused": {f for r in shown_refused for f in r["faces"]}}
    # the refused grip takes the grasp view's first place (nothing else grips there)
    order = ("refused", *view["priority"][which]) if which == "grasp" else (*view["priority"][which], "refused")
    roles = [next((r for r in order if name in sets[r]), "other") for name in P["faces"]]

    gripper2scene = None
    vise_boxes = None
    if which == "grasp":
        part2scene = np.asarray(view["part2scene"], dtype=float)
        if grip and grip["grip"] and grip["grip"]["poses"]:
            pose = grip["grip"]["poses"][sel["grip_pose"] or 0]
            gripper2scene = np.asarray(pose["gripper2scene"], dtype=float)
    else:
        if not (clamp and clamp["clamp"] and clamp["clamp"]["poses"]):
            return None
        part2scene = np.asarray(clamp["clamp"]["poses"][sel["clamp_pose"] or 0]["part2vise"], dtype=float)
        vise_boxes = clamp["vise_boxes"]
        if grip and grip is not clamp and grip["grip"] and grip["grip"]["poses"]:
            pose = grip["grip"]["poses"][sel["grip_pose"] or 0]
            gripper2scene = part2scene @ np.asarray(pose["gripper2part"], dtype=float)

    v = _transform(part2scene, verts)
    size = float(max(np.ptp(v, axis=0).max(), 1.0)) if len(v) else 1.0
    step = size / 6  # polygons are cut to this size so that the depth sort works
    # the clamp view shows the vise around the part, not the whole vise: a 10 mm part
    # in a 200 mm vise would be a speck (the grasp view shows the whole gripper)
    window = None
    if which == "clamp" and len(v):
        margin = max(CLAMP_VIEW_MARGIN_REL * size, CLAMP_VIEW_MARGIN_MM)
        window = (v.min(axis=0) - margin, v.max(axis=0) + margin)
    polys: list[tuple] = []
    tri = v[tris_idx] if len(tris_idx) else np.zeros((0, 3, 3))
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]) if len(tri) else np.zeros((0, 3))
    front = np.flatnonzero(normals @ d > 0) if len(tri) else np.zeros(0, dtype=np.int64)
    sub, ids = _subdivide_triangles(tri[front], front, step)
    for t, i in zip(sub, ids):
        polys.append((t, _rgb(pal[roles[tface[i]]]), 1.0, normals[i], 1, 0.0))
    occluders = [tri]

    def add_boxes(boxes, box2scene, colour_of, alpha_of, layer_of):
        for b in boxes:
            alpha = alpha_of(b[0])
            for q in _box_polys([b], box2scene):
                n = np.cross(q[1] - q[0], q[3] - q[0])
                if alpha >= 0.99 and n @ d <= 0:
                    continue
                layer = layer_of(b[0])
                # pads and jaws lie on the part's faces: in the depth sort (only: the
                # projection is orthographic) they move towards the camera to win the tie
                shift = d * (step / 2) if layer == 1 else 0.0
                for piece in _subdivide_quad(q, step):
                    polys.append((piece, _rgb(pal[colour_of(b[0])]), alpha, n, layer, shift))
            if alpha >= 0.99:
                occluders.append(_box_triangles([b], box2scene))

    if which == "grasp" and view["table"] is not None:
        x0, x1 = view["table"]["x"]
        y0, y1 = view["table"]["y"]
        q = np.array([[x0, y0, 0.0], [x1, y0, 0.0], [x1, y1, 0.0], [x0, y1, 0.0]])
        polys.append((q, _rgb(pal["table"]), 1.0, np.array([0.0, 0.0, 1.0]), 0, 0.0))
    if vise_boxes is not None:
        if window is not None:
            vise_boxes = _crop_boxes(vise_boxes, *window)
        # jaws standing higher than the part would hide it: then they are drawn translucent
        # over everything (as the fingers are), and the part shows through the near one
        jaw_top = max((b[3] + b[6] / 2 for b in vise_boxes if b[0].startswith("jaw")), default=-math.inf)
        low = len(v) > 0 and float(v[:, 2].max()) < jaw_top - 1e-6
        jaw_alpha, jaw_layer = (JAW_ALPHA, 2) if low else (1.0, 1)
        add_boxes(vise_boxes, np.eye(4), lambda n: "jaw" if n.startswith("jaw") else "vise",
                  lambda n: jaw_alpha if n.startswith("jaw") else 1.0, lambda n: jaw_layer if n.startswith("jaw") else 0)
    if gripper2scene is not None:
        add_boxes(grip["gripper_boxes"], gripper2scene, lambda n: "pad" if n.startswith("pad") else "gripper",
                  lambda n: 1.0 if n.startswith("pad") else 0.45, lambda n: 1 if n.startswith("pad") else 2)

    E = np.asarray(P["edges"], dtype=float).reshape(-1, 2, 3)
    EF = np.asarray(P["edge_faces"], dtype=np.int64).reshape(-1, 2)
    exposed_idx = {P["faces"].index(n) for n in view["exposed"] if n in P["faces"]}
    segs = []
    if len(E):
        ends = _transform(part2scene, E.reshape(-1, 3)).reshape(-1, 2, 3)
        for (a, b), seg in zip(EF, ends):
            thick = bool(a in exposed_idx or b in exposed_idx)
            segs.append((seg, _rgb(pal["exposed"] if thick else pal["edge"]), thick, (int(a), int(b))))
    lp = _transform(part2scene, np.asarray(P["label_points"], dtype=float).reshape(-1, 3))
    labels = [(lp[k], name) for k, name in enumerate(P["faces"]) if roles[k] != "other"]
    return {"polys": polys, "segs": segs, "labels": labels, "occluders": np.concatenate(occluders), "size": size,
            "window": window}


def _crop_boxes(boxes, lo: np.ndarray, hi: np.ndarray) -> list:
    """Axis-aligned boxes [name, cx, cy, cz, sx, sy, sz] cut to the box lo–hi (those
    wholly outside left out)."""
    out = []
    for b in boxes:
        c, half = np.asarray(b[1:4], dtype=float), np.asarray(b[4:7], dtype=float) / 2
        a, z = np.maximum(c - half, lo), np.minimum(c + half, hi)
        if np.all(z > a):
            out.append([b[0], *((a + z) / 2).tolist(), *(z - a).tolist()])
    return out


def _visible(points: np.ndarray, d: np.ndarray, occluders: np.ndarray, start: float) -> np.ndarray:
    """(k,) bool: whether each point sees the camera (nothing opaque along +d beyond ``start``)."""
    from types import SimpleNamespace

    from ..raycast import RayCaster

    if len(points) == 0:
        return np.zeros(0, dtype=bool)
    if len(occluders) == 0:
        return np.ones(len(points), dtype=bool)
    mesh = SimpleNamespace(vertices=occluders.reshape(-1, 3), triangles=np.arange(len(occluders) * 3).reshape(-1, 3))
    free = RayCaster(mesh).free_distance(points, d, start=start)
    return ~np.isfinite(free)


def _draw_view(ax, scene: dict, cam: dict, d: np.ndarray) -> None:
    """Draw one view on a 3-D axes: polygons (two layers, depth-sorted by matplotlib,
    orthographic), visible edges and labels on top (hidden ones removed by ray casting)."""
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    clip = scene.get("window") is not None
    light = d * 0.8 + np.array([0.0, 0.0, 0.6])
    light /= np.linalg.norm(light)
    polys = scene["polys"]
    for layer in (0, 1, 2):
        group = [p for p in polys if p[4] == layer]
        if not group:
            continue
        cols = [(*_shade(p[1], p[3], light), p[2]) for p in group]
        # opaque polygons get an edge in their own colour, to hide the seams between them
        edges = [c if c[3] >= 0.99 else (0.0, 0.0, 0.0, 0.0) for c in cols]
        ax.add_collection3d(Poly3DCollection([p[0] + p[5] for p in group], facecolors=cols, edgecolors=edges,
                                             linewidths=0.7, zorder=1 + layer), autolim=False, axlim_clip=clip)
    size = scene["size"]
    # edges: cut in short pieces, keep those whose middle sees the camera
    pieces, colours, widths = [], [], []
    for ends, rgb, thick, _faces in scene["segs"]:
        a0, a1 = ends
        n = max(1, int(math.ceil(float(np.linalg.norm(a1 - a0)) / (size / 40))))
        for j in range(n):
            pieces.append(np.array([a0 + (a1 - a0) * (j / n), a0 + (a1 - a0) * ((j + 1) / n)]))
            colours.append(rgb)
            widths.append(2.6 if thick else 0.8)
    if pieces:
        mids = np.array([p.mean(axis=0) for p in pieces])
        seen = _visible(mids, d, scene["occluders"], start=size * 0.01)
        keep = [i for i in np.flatnonzero(seen)]
        # thick (exposed) outlines over thin ones
        keep.sort(key=lambda i: widths[i])
        if keep:
            ax.add_collection3d(Line3DCollection([pieces[i] for i in keep], colors=[colours[i] for i in keep],
                                                 linewidths=[widths[i] for i in keep], zorder=2.5), autolim=False,
                                axlim_clip=clip)
    if scene["labels"]:
        pts = np.array([p for p, _ in scene["labels"]])
        seen = _visible(pts, d, scene["occluders"], start=size * 0.005)
        for (p, text), ok in zip(scene["labels"], seen):
            if ok:
                ax.text(*p, text, fontsize=9, color="black", zorder=5, ha="center", va="center")
    allp = np.concatenate([p[0] for p in polys])
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    if scene.get("window") is not None:  # what sticks out of the window (the gripper's top) is not drawn
        pad = 1e-3 * float(np.max(scene["window"][1] - scene["window"][0]))  # the cropped boxes end on the window
        lo, hi = np.maximum(lo, scene["window"][0] - pad), np.minimum(hi, scene["window"][1] + pad)
    span = np.maximum(hi - lo, 1e-6)
    ax.set_proj_type("ortho")
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(tuple(span / span.max()))
    ax.view_init(elev=cam["elev"], azim=cam["azim"])
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)")
    from matplotlib.ticker import MaxNLocator

    for k, axis in enumerate((ax.xaxis, ax.yaxis, ax.zaxis)):  # round ticks, fewer on a short axis: never crammed
        axis.set_major_locator(MaxNLocator(nbins=max(1, int(round(4 * span[k] / span.max()))), steps=[1, 2, 2.5, 5, 10]))
    ax.tick_params(labelsize=7)


#: the report pages' content security policy: the page loads nothing from anywhere
PAGE_CSP = ("default-src 'none'; script-src 'unsafe-inline'; style-src 'unsafe-inline'; "
            "img-src data: blob:; font-src data:; connect-src 'none'; base-uri 'none'; form-action 'none'")


def page_head(title: str, css: str) -> str:
    """The start of a self-contained report page, through ``</head>``: the charset, the
    CSP, the viewport, the generator, the title (escaped) and the CSS."""
    from .. import __version__

    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="{PAGE_CSP}">
<meta name="viewport" content="width=device-width, initial-scale=1">
<meta name="generator" content="gripselect {_esc(__version__)}">
<title>{_esc(title)}</title>
<style>{css}</style>
</head>"""


def inline_plotly() -> str:
    """plotly.js to inline in a ``<script>``: a ``</script`` in it (any case) escaped."""
    import re

    from ..extras import require

    js = require("plotly.offline", "report", "the HTML report").get_plotlyjs()
    if "</script" in js.lower():  # pragma: no cover - never in a released bundle
        js = re.sub(r"</(script)", r"<\\/\1", js, flags=re.IGNORECASE)
    return js


def write_png(plan, path, *, size: tuple[int, int] = (1600, 760), dpi: int = 100) -> Path:
    """Write a still picture of the plan (the grasp view and, with a vise, the clamp view)
    to ``path``; returns the path.

    Drawn with matplotlib (Agg: no browser, no display): the same scene, colours and
    cameras as the HTML report's initial views.  size : pixels (width, height).
    """
    import io

    from ..extras import require

    require("matplotlib", "report", "the PNG picture")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    view = view_model(plan)
    sel = view["selection"]
    panels = ["grasp"] + (["clamp"] if plan.setup.vise is not None else [])
    fig = Figure(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi, facecolor="white")
    FigureCanvasAgg(fig)
    bits = []
    if sel["clamp"] is not None:
        bits.append("clamp #{} {}".format(sel["clamp"], " & ".join(plan.candidate(sel["clamp"]).faces)))
    if sel["grip"] is not None:
        bits.append("grip #{} {}".format(sel["grip"], " & ".join(plan.candidate(sel["grip"]).faces)))
    head = f"gripselect: {plan.part.name} ({sel['status']})"
    fig.suptitle(head + ("  ·  " + ",  ".join(bits) if bits else ""), fontsize=13)
    # a refused part: the candidate that came closest, and why it was refused
    why = []
    for side, r in (("grip", sel["refused"]["grip"]), ("clamp", sel["refused"]["clamp"])):
        if r and (plan.grips if side == "grip" else plan.clamps) is not None:
            msg = r["message"] if len(r["message"]) <= 110 else r["message"][:107] + "..."
            why.append(f"no {side}: best refused #{r['candidate']} {' & '.join(r['faces'])} ({PALETTE_NAMES['refused']}): "
                       f"{r['code']}: {msg}")
    if why:
        fig.text(0.5, 0.935, "\n".join(why), ha="center", va="top", fontsize=10, color="#7a1f5c")
    for k, which in enumerate(panels):
        ax = fig.add_subplot(1, len(panels), k + 1, projection="3d")
        ax.computed_zorder = False
        cam = view["cameras"][which]
        e, a = math.radians(cam["elev"]), math.radians(cam["azim"])
        d = np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])
        if which == "grasp":
            title = "Grasp: on the table (world frame)" if view["grasp_frame"] == "world" else "Grasp: part frame"
        else:
            title = "Clamp: in the vise (vise frame), gripper at hand-over"
        ax.set_title(title, fontsize=11)
        scene = _scene(view, which, d)
        if scene is None:
            empty = "no clamp was selected" if sel["clamp"] is None else "no concrete clamp pose was computed"
            ax.text2D(0.5, 0.5, f"nothing in the vise: {empty} ({sel['status']})", transform=ax.transAxes, ha="center")
            ax.set_axis_off()
            continue
        _draw_view(ax, scene, cam, d)
    handles = [Patch(facecolor=PALETTE[r], edgecolor="none", label=ROLE_LABELS[r]) for r in ROLES]
    handles += [Patch(facecolor=PALETTE["pad"], label="gripper pads"),
                Patch(facecolor=PALETTE["gripper"], alpha=0.45, label="fingers, palm"),
                Patch(facecolor=PALETTE["jaw"], label="vise jaws"), Patch(facecolor=PALETTE["vise"], label="vise bed, parallels"),
                Patch(facecolor=PALETTE["table"], edgecolor="#999999", label="table")]
    if any(sel["refused"].values()):
        handles.append(Patch(facecolor=PALETTE["refused"], label="best refused"))
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), frameon=False, fontsize=9)
    fig.subplots_adjust(left=0.01, right=0.99, top=0.9 - 0.035 * len(why), bottom=0.08, wspace=0.02)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, facecolor="white")
    return _write_bytes(Path(path), buf.getvalue())
