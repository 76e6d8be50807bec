"""The task's HTML report: the steps, with step buttons and a slider that move the
part, the gripper and the vise through the sequence (plotly.js, inlined: the file
makes no network request)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..collision import gripper_boxes, vise_boxes

__all__ = ["task_view", "task_html", "write_task_html"]

_BOX_TRIS = [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1], [2, 3, 7], [2, 7, 6], [0, 2, 6],
             [0, 6, 4], [1, 5, 7], [1, 7, 3]]
_SIGNS = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], dtype=float)


def _esc(x) -> str:
    import html

    return html.escape(str(x), quote=True)


def _mesh(boxes, box2world) -> dict:
    """Boxes placed by box2world as one triangle mesh (x, y, z, i, j, k), mm."""
    xs, ys, zs, ii, jj, kk = [], [], [], [], [], []
    m = np.asarray(box2world, dtype=float)
    for b in boxes:
        corners = np.asarray(b.center) + _SIGNS * (np.asarray(b.size) / 2)
        w = corners @ m[:3, :3].T + m[:3, 3]
        base = len(xs)
        xs += [round(float(v), 3) for v in w[:, 0]]
        ys += [round(float(v), 3) for v in w[:, 1]]
        zs += [round(float(v), 3) for v in w[:, 2]]
        for a, b2, c in _BOX_TRIS:
            ii.append(base + a)
            jj.append(base + b2)
            kk.append(base + c)
    return {"x": xs, "y": ys, "z": zs, "i": ii, "j": jj, "k": kk}


def task_view(t) -> dict:
    """What the page draws: the part mesh (part frame) and, per step, the part's pose,
    the gripper's and the vise's boxes in the world."""
    part = t.part
    g, v = t.setup.gripper, t.setup.vise
    steps = []
    for s in t.steps:
        item = {"index": s.index, "name": s.name, "where": s.where, "text": s.text, "ok": s.ok,
                "part2world": [[round(float(x), 6) for x in row] for row in np.asarray(s.part2world)],
                "checks": [c.to_dict() for c in s.checks]}
        if s.gripper2world is not None and s.gripper_opening_mm is not None:
            item["gripper"] = _mesh(gripper_boxes(g, s.gripper_opening_mm), s.gripper2world)
        if t.vise2world is not None and v is not None and s.vise_opening_mm is not None:
            item["vise"] = _mesh(vise_boxes(v, s.vise_opening_mm), t.vise2world)
        steps.append(item)
    lo, hi = part.vertices.min(axis=0), part.vertices.max(axis=0)
    size = float(np.max(hi - lo))
    # the table under the stations: where the part goes and the vise, with a margin
    xy = [np.asarray(s.part2world)[:2, 3] for s in t.steps] or [np.asarray(t.base.placement.part2world)[:2, 3]]
    if t.vise2world is not None:
        xy.append(np.asarray(t.vise2world)[:2, 3])
    xy = np.asarray(xy)
    margin = size + 100.0
    table = [round(float(xy[:, 0].min() - margin), 3), round(float(xy[:, 0].max() + margin), 3),
             round(float(xy[:, 1].min() - margin), 3), round(float(xy[:, 1].max() + margin), 3)]
    return {
        "part": {"name": part.name.strip(), "vertices": np.round(part.vertices, 4).tolist(),
                 "triangles": np.asarray(part.triangles).tolist()},
        "steps": steps,
        "table": table,
        "colours": {"part": "#8aa1b1", "gripper": "#e07b39", "vise": "#5b7553", "table": "#d9d4c7"},
    }


_JS = r"""
(function () {
  "use strict";
  var V = JSON.parse(document.getElementById("gs-task-view").textContent);
  var el = document.getElementById("gs-task-plot");
  var slider = document.getElementById("gs-step-slider");
  var label = document.getElementById("gs-step-label");
  var buttons = Array.prototype.slice.call(document.querySelectorAll("button.gs-step"));
  var tris = V.part.triangles;
  function xf(m, pts) {
    var X = [], Y = [], Z = [];
    pts.forEach(function (p) {
      X.push(m[0][0] * p[0] + m[0][1] * p[1] + m[0][2] * p[2] + m[0][3]);
      Y.push(m[1][0] * p[0] + m[1][1] * p[1] + m[1][2] * p[2] + m[1][3]);
      Z.push(m[2][0] * p[0] + m[2][1] * p[1] + m[2][2] * p[2] + m[2][3]);
    });
    return { x: X, y: Y, z: Z };
  }
  function mesh(name, m, colour, opacity) {
    return { type: "mesh3d", name: name, x: m.x, y: m.y, z: m.z, i: m.i, j: m.j, k: m.k, color: colour,
             opacity: opacity, flatshading: true, hoverinfo: "name", showlegend: true };
  }
  function traces(k) {
    var s = V.steps[k];
    var p = xf(s.part2world, V.part.vertices);
    var out = [mesh("part", { x: p.x, y: p.y, z: p.z, i: tris.map(function (t) { return t[0]; }),
                              j: tris.map(function (t) { return t[1]; }), k: tris.map(function (t) { return t[2]; }) },
                    V.colours.part, 1.0)];
    var T = V.table;
    out.push(mesh("table", { x: [T[0], T[1], T[1], T[0]], y: [T[2], T[2], T[3], T[3]], z: [0, 0, 0, 0], i: [0, 0],
                             j: [1, 2], k: [2, 3] }, V.colours.table, 0.35));
    if (s.vise) out.push(mesh("vise", s.vise, V.colours.vise, 0.55));
    if (s.gripper) out.push(mesh("gripper", s.gripper, V.colours.gripper, 0.6));
    return out;
  }
  var layout = { margin: { l: 0, r: 0, t: 0, b: 0 }, uirevision: "keep", showlegend: true,
                 scene: { aspectmode: "data", camera: { eye: { x: 0.9, y: -1.3, z: 0.8 } },
                          xaxis: { title: "x mm" }, yaxis: { title: "y mm" }, zaxis: { title: "z mm" } } };
  function show(k) {
    k = Math.max(0, Math.min(V.steps.length - 1, k));
    var s = V.steps[k];
    slider.value = k;
    label.textContent = "step " + s.index + " of " + V.steps.length + ": " + s.name + " (" + s.where + ") " + s.text +
      (s.ok ? "" : " — CHECK FAILED");
    buttons.forEach(function (b, i) { b.classList.toggle("on", i === k); });
    document.querySelectorAll("tr.gs-step-row").forEach(function (r, i) { r.classList.toggle("on", i === k); });
    window.gripselectStep = k;
    return Plotly.react(el, traces(k), layout, { displaylogo: false, responsive: true });
  }
  buttons.forEach(function (b, i) { b.addEventListener("click", function () { show(i); }); });
  slider.addEventListener("input", function () { show(parseInt(slider.value, 10)); });
  document.getElementById("gs-prev").addEventListener("click", function () { show(window.gripselectStep - 1); });
  document.getElementById("gs-next").addEventListener("click", function () { show(window.gripselectStep + 1); });
  if (V.steps.length) show(0).then(function () { window.gripselectReady = true; });
  else window.gripselectReady = true;
})();
"""

_CSS = """
body { font: 14px/1.4 system-ui, sans-serif; margin: 0; color: #222; }
header, main, footer { padding: 0.5em 1em; }
#gs-task-plot { width: 100%; height: 60vh; border: 1px solid #ccc; }
.controls { margin: 0.5em 0; display: flex; flex-wrap: wrap; gap: 0.25em; align-items: center; }
button.gs-step { border: 1px solid #999; background: #f4f4f4; padding: 0.2em 0.5em; cursor: pointer; }
button.gs-step.on { background: #e07b39; color: white; }
button.gs-step.bad { border-color: #c00; }
#gs-step-slider { width: 100%; }
table { border-collapse: collapse; } td, th { border-bottom: 1px solid #ddd; padding: 0.2em 0.5em; text-align: left; vertical-align: top; }
tr.gs-step-row.on { background: #fde8db; }
.fail { color: #b00; } .ok { color: #070; }
"""


def task_html(t) -> str:
    """The task report as one self-contained HTML document."""
    from .. import __version__
    from .html import inline_plotly, page_head
    from .taskout import task_to_dict

    view = task_view(t)
    doc = task_to_dict(t)

    def script_json(x) -> str:
        return json.dumps(x, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")

    buttons = "".join(f'<button type="button" class="gs-step{"" if s.ok else " bad"}" data-step="{i}" '
                      f'title="{_esc(s.text)}">{s.index} {_esc(s.name)}</button>' for i, s in enumerate(t.steps))
    rows = []
    for s in t.steps:
        grasp = "-" if s.grasp is None else f"#{t.grasps[s.grasp].candidate}"
        checks = "; ".join(f'<span class="{"ok" if c.ok else "fail"}">{_esc(c.against)}: {_esc(c.message)}</span>'
                           for c in s.checks)
        rows.append(f'<tr class="gs-step-row"><td>{s.index}</td><td>{_esc(s.name)}</td><td>{_esc(s.where)}</td>'
                    f'<td>{grasp}</td><td>{_esc(s.text)}</td><td>{checks}</td></tr>')
    failures = "".join(f"<li>{_esc(st)}: {_esc(c)}: {_esc(m)}</li>" for st, c, m in t.failures)
    notes = "".join(f"<li>{_esc(n)}</li>" for n in t.notes)
    plotly_js = inline_plotly()
    clamp = (f"c.c. #{t.clamp.candidate} standing on {', '.join(t.clamp_pose.support)}" if t.clamp is not None else "–")
    grasps = ", ".join(f"#{g.candidate} ({t.grasp_roles[i]})" for i, g in enumerate(t.grasps)) or "–"
    n = max(0, len(t.steps) - 1)
    return f"""{page_head(f"gripselect task: {t.part.name.strip()}", _CSS)}
<body>
<header>
<h1>gripselect task: {_esc(t.spec.text)}</h1>
<p>status <b>{_esc(t.status)}</b> · clamp {_esc(clamp)} · grasps {_esc(grasps)} · regrasps {t.regrasps}</p>
</header>
<main>
<div class="controls"><button type="button" id="gs-prev">◀ previous</button><button type="button" id="gs-next">next ▶</button>
<span id="gs-step-label"></span></div>
<input type="range" id="gs-step-slider" min="0" max="{n}" value="0" step="1" aria-label="step">
<div class="controls" id="gs-step-buttons">{buttons}</div>
<div id="gs-task-plot"></div>
<h2>Steps</h2>
<table><thead><tr><th>#</th><th>step</th><th>where</th><th>grip</th><th>what</th><th>checks</th></tr></thead>
<tbody>{"".join(rows)}</tbody></table>
{f"<h2>Why there is no sequence</h2><ul>{failures}</ul>" if failures else ""}
{f"<h2>Notes</h2><ul>{notes}</ul>" if notes else ""}
</main>
<footer>gripselect {_esc(__version__)} · schema {_esc(doc["schema"])} · lengths in mm · world: the table top is z = 0 · drawn with plotly.js (inlined)</footer>
<script type="application/json" id="gs-task-view">{script_json(view)}</script>
<script type="application/json" id="gs-task-data">{script_json(doc)}</script>
<script>{plotly_js}</script>
<script>{_JS}</script>
</body>
</html>
"""


def write_task_html(t, path) -> Path:
    path = Path(path)
    from ..errors import UsageError

    from ..gate import write_output

    # never into a pipe nobody reads (that would block for ever), a folder or a link loop
    return write_output(path, task_html(t).encode("utf-8"), "task report", UsageError)
