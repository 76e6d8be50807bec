/* gripselect report: draws the view model (gs-view-data) with plotly.js and wires the
 * candidate table to the two views.  Everything is in the page; nothing is fetched.
 * Frames are 4x4 nested arrays, mm.  window.gripselectReady is set once both views
 * have been drawn (the tests wait for it). */
(function () {
  "use strict";

  var V = JSON.parse(document.getElementById("gs-view-data").textContent);
  var D = JSON.parse(document.getElementById("gs-plan-data").textContent);
  var PAL = V.palette;
  var ROLES = ["grip", "clamp", "exposed", "refused", "other"];
  var REFUSED = V.selection.refused || {};
  var BOX_TRIS = V.box_triangles;
  var SIGNS = [];
  [-1, 1].forEach(function (i) { [-1, 1].forEach(function (j) { [-1, 1].forEach(function (k) { SIGNS.push([i, j, k]); }); }); });

  var cand = {};
  V.candidates.forEach(function (c) { cand[c.id] = c; });
  var doc = {};
  D.candidates.forEach(function (c) { doc[c.id] = c; });

  var S = {};
  function toSelection() {
    S.grip = V.selection.grip;
    S.clamp = V.selection.clamp;
    S.gripPose = V.selection.grip_pose || 0;
    S.clampPose = V.selection.clamp_pose || 0;
  }
  toSelection();

  // -- frames -------------------------------------------------------------------------------------
  function apply(m, p) {
    return [m[0][0] * p[0] + m[0][1] * p[1] + m[0][2] * p[2] + m[0][3],
            m[1][0] * p[0] + m[1][1] * p[1] + m[1][2] * p[2] + m[1][3],
            m[2][0] * p[0] + m[2][1] * p[1] + m[2][2] * p[2] + m[2][3]];
  }
  function mmul(a, b) {
    var out = [];
    for (var r = 0; r < 4; r++) {
      out.push([]);
      for (var c = 0; c < 4; c++) {
        var s = 0;
        for (var k = 0; k < 4; k++) s += a[r][k] * b[k][c];
        out[r].push(s);
      }
    }
    return out;
  }
  function points(m, list) {
    var X = [], Y = [], Z = [];
    list.forEach(function (p) { var q = apply(m, p); X.push(q[0]); Y.push(q[1]); Z.push(q[2]); });
    return { x: X, y: Y, z: Z };
  }

  // -- what is shown --------------------------------------------------------------------------------
  function graspPose() {
    var c = cand[S.grip];
    if (!c || !c.grip || !c.grip.poses.length) return null;
    return c.grip.poses[Math.min(S.gripPose, c.grip.poses.length - 1)];
  }
  function clampPose() {
    var c = cand[S.clamp];
    if (!c || !c.clamp || !c.clamp.poses.length) return null;
    return c.clamp.poses[Math.min(S.clampPose, c.clamp.poses.length - 1)];
  }
  function refusedShown() {
    // nothing selected on a side: the candidate that came closest, and why it was refused
    var r = [];
    if (S.grip == null && REFUSED.grip) r.push(REFUSED.grip);
    if (S.clamp == null && REFUSED.clamp) r.push(REFUSED.clamp);
    return r;
  }
  function faceRoles(view) {
    var refused = [];
    refusedShown().forEach(function (r) { refused = refused.concat(r.faces); });
    var sets = {
      grip: S.grip != null && cand[S.grip] ? cand[S.grip].faces : [],
      clamp: S.clamp != null && cand[S.clamp] ? cand[S.clamp].faces : [],
      exposed: Object.keys(V.exposed),
      refused: refused
    };
    var order = view === "grasp" ? ["refused"].concat(V.priority[view]) : V.priority[view].concat(["refused"]);
    return V.part.faces.map(function (name) {
      for (var i = 0; i < order.length; i++) if (sets[order[i]].indexOf(name) >= 0) return order[i];
      return "other";
    });
  }
  function roleName(role) {
    if (role === "refused") {
      return "best refused: " + refusedShown().map(function (r) { return "#" + r.candidate + " " + r.faces.join(" & ") + " (" + r.code + ")"; }).join(", ");
    }
    var label = V.role_labels[role];
    if (role === "grip" && S.grip != null) return label + " (#" + S.grip + ": " + cand[S.grip].faces.join(" & ") + ")";
    if (role === "clamp" && S.clamp != null) return label + " (#" + S.clamp + ": " + cand[S.clamp].faces.join(" & ") + ")";
    if (role === "exposed" && V.expose.length) return label + " (" + V.expose.join(", ") + ")";
    return label;
  }

  // -- traces -------------------------------------------------------------------------------------
  var LIGHT = { ambient: 0.65, diffuse: 0.45, specular: 0.04, roughness: 0.9, fresnel: 0.0 };

  function fileColorTraces(xyz) {
    // the part in its file's face colours (faces without one in the "other" grey)
    var tris = V.part.triangles, tf = V.part.triangle_face, fc = V.part.face_colors;
    var groups = {}, order = [];
    for (var t = 0; t < tris.length; t++) {
      var c = fc[tf[t]] || "";
      if (!groups[c]) { groups[c] = { I: [], J: [], K: [] }; order.push(c); }
      groups[c].I.push(tris[t][0]); groups[c].J.push(tris[t][1]); groups[c].K.push(tris[t][2]);
    }
    return order.map(function (c) {
      var name = c ? "file colour " + c : "no colour in the file";
      return { type: "mesh3d", name: name, legendgroup: "file:" + c, showlegend: true, x: xyz.x, y: xyz.y, z: xyz.z,
               i: groups[c].I, j: groups[c].J, k: groups[c].K, color: c || PAL.other, opacity: 1, flatshading: true,
               lighting: LIGHT, hoverinfo: "name", hovertemplate: name + "<br>x %{x:.2f}, y %{y:.2f}, z %{z:.2f} mm<extra></extra>" };
    });
  }

  function partTraces(part2scene, roles, skipLabels) {
    var xyz = points(part2scene, V.part.vertices);
    var tris = V.part.triangles, tf = V.part.triangle_face;
    var out = S.fileColors && V.part.face_colors ? fileColorTraces(xyz) : [];
    if (!out.length) ROLES.forEach(function (role) {
      var I = [], J = [], K = [];
      for (var t = 0; t < tris.length; t++) {
        if (roles[tf[t]] === role) { I.push(tris[t][0]); J.push(tris[t][1]); K.push(tris[t][2]); }
      }
      if (!I.length) return;
      out.push({ type: "mesh3d", name: roleName(role), legendgroup: role, showlegend: true, x: xyz.x, y: xyz.y, z: xyz.z,
                 i: I, j: J, k: K, color: PAL[role] || PAL.other, opacity: 1, flatshading: true, lighting: LIGHT,
                 hoverinfo: "name", hovertemplate: roleName(role) + "<br>x %{x:.2f}, y %{y:.2f}, z %{z:.2f} mm<extra></extra>" });
    });
    // face boundaries, and the exposed faces' outlines in their colour
    var thin = { x: [], y: [], z: [] }, thick = { x: [], y: [], z: [] };
    var exposedIdx = {};
    V.part.faces.forEach(function (n, i) { if (V.exposed[n]) exposedIdx[i] = true; });
    V.part.edges.forEach(function (e, k) {
      var f = V.part.edge_faces[k];
      var dst = (exposedIdx[f[0]] || exposedIdx[f[1]]) ? thick : thin;
      var a = apply(part2scene, [e[0], e[1], e[2]]), b = apply(part2scene, [e[3], e[4], e[5]]);
      dst.x.push(a[0], b[0], null); dst.y.push(a[1], b[1], null); dst.z.push(a[2], b[2], null);
    });
    if (thin.x.length) out.push({ type: "scatter3d", mode: "lines", name: "face edges", x: thin.x, y: thin.y, z: thin.z,
                                  line: { color: PAL.edge, width: 2 }, hoverinfo: "skip", showlegend: false });
    if (thick.x.length) out.push({ type: "scatter3d", mode: "lines", name: "exposed (outline)", legendgroup: "exposed",
                                   x: thick.x, y: thick.y, z: thick.z, line: { color: PAL.exposed, width: 7 }, hoverinfo: "skip" });
    // names of the faces that have a role
    var L = { x: [], y: [], z: [], text: [] };
    V.part.faces.forEach(function (n, i) {
      if (roles[i] === "other" || (skipLabels && skipLabels.indexOf(n) >= 0)) return;
      var p = apply(part2scene, V.part.label_points[i]);
      L.x.push(p[0]); L.y.push(p[1]); L.z.push(p[2]); L.text.push(n);
    });
    if (L.x.length) out.push({ type: "scatter3d", mode: "text", name: "face names", x: L.x, y: L.y, z: L.z, text: L.text,
                               textfont: { size: 14, color: "#000" }, hoverinfo: "text" });
    return out;
  }

  function boxTraces(boxes, box2scene, groups) {
    // groups: [{test(name), name, color, opacity}] → one mesh per group
    var out = [];
    groups.forEach(function (g) {
      var X = [], Y = [], Z = [], I = [], J = [], K = [];
      boxes.forEach(function (b) {
        if (!g.test(b[0])) return;
        var base = X.length;
        SIGNS.forEach(function (s) {
          var p = apply(box2scene, [b[1] + s[0] * b[4] / 2, b[2] + s[1] * b[5] / 2, b[3] + s[2] * b[6] / 2]);
          X.push(p[0]); Y.push(p[1]); Z.push(p[2]);
        });
        BOX_TRIS.forEach(function (t) { I.push(base + t[0]); J.push(base + t[1]); K.push(base + t[2]); });
      });
      if (!I.length) return;
      out.push({ type: "mesh3d", name: g.name, x: X, y: Y, z: Z, i: I, j: J, k: K, color: g.color, opacity: g.opacity,
                 flatshading: true, lighting: LIGHT, hoverinfo: "name" });
    });
    return out;
  }
  function isPad(n) { return n.indexOf("pad") === 0; }
  function isJaw(n) { return n.indexOf("jaw") === 0; }
  function gripperTraces(c, gripper2scene, suffix, hit) {
    hit = hit || {};
    var hitNames = Object.keys(hit);
    var groups = [
      { test: function (n) { return isPad(n) && !hit[n]; }, name: "gripper pads" + suffix, color: PAL.pad, opacity: 0.95 },
      { test: function (n) { return !isPad(n) && !hit[n]; }, name: "fingers, palm (" + V.gripper + ")" + suffix, color: PAL.gripper, opacity: 0.45 }
    ];
    if (hitNames.length) groups.push({ test: function (n) { return !!hit[n]; }, name: "colliding: " + hitNames.join(", "), color: PAL.collision, opacity: 0.9 });
    return boxTraces(c.gripper_boxes, gripper2scene, groups);
  }

  // -- oriented boxes: do two intersect? (separating axes; what the planner asks python-fcl) --
  function obb(b, m) {
    var c = apply(m, [b[1], b[2], b[3]]);
    var ax = [0, 1, 2].map(function (k) { return [m[0][k], m[1][k], m[2][k]]; });
    return { c: c, ax: ax, h: [b[4] / 2, b[5] / 2, b[6] / 2] };
  }
  function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
  function cross(a, b) { return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]; }
  function intersects(A, B) {
    var t = [B.c[0] - A.c[0], B.c[1] - A.c[1], B.c[2] - A.c[2]];
    var axes = A.ax.concat(B.ax);
    A.ax.forEach(function (a) { B.ax.forEach(function (b) { var n = cross(a, b); if (dot(n, n) > 1e-12) axes.push(n); }); });
    for (var i = 0; i < axes.length; i++) {
      var L = axes[i], ra = 0, rb = 0;
      for (var k = 0; k < 3; k++) { ra += A.h[k] * Math.abs(dot(A.ax[k], L)); rb += B.h[k] * Math.abs(dot(B.ax[k], L)); }
      if (Math.abs(dot(t, L)) > ra + rb + 1e-9 * Math.sqrt(dot(L, L))) return false;
    }
    return true;
  }
  function sharedFaces() {
    if (S.grip == null || S.clamp == null || S.grip === S.clamp) return [];
    var g = cand[S.grip].faces, c = cand[S.clamp].faces;
    return g.filter(function (f) { return c.indexOf(f) >= 0; });
  }
  // the gripper (at the grasp shown) against the vise (at the clamp shown) at the hand-over:
  // [[gripper box, vise box], …]; null when there is nothing to test
  function collisions() {
    var gp = graspPose(), cp = clampPose();
    if (!gp || !cp || S.grip === S.clamp) return null;
    var g2v = mmul(cp.part2vise, gp.gripper2part), I4 = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]];
    var vb = cand[S.clamp].vise_boxes.map(function (b) { return [b[0], obb(b, I4)]; });
    var out = [];
    cand[S.grip].gripper_boxes.forEach(function (b) {
      var A = obb(b, g2v);
      vb.forEach(function (v) { if (intersects(A, v[1])) out.push([b[0], v[0]]); });
    });
    return out;
  }

  // the contact patches of the grasp shown, drawn on its faces at their true size, with the
  // name and area of each beside its pad (a leader line points at a patch too small to see)
  function patchTraces(pose, part2scene) {
    if (!pose || !pose.patches) return [];
    var X = [], Y = [], Z = [], I = [], J = [], K = [];
    var L = { x: [], y: [], z: [], text: [] }, lead = { x: [], y: [], z: [] };
    pose.patches.forEach(function (p, side) {
      var cx = 0, cy = 0, cz = 0, n = p.tris.length;
      p.tris.forEach(function (q) {
        var a = apply(part2scene, q);
        X.push(a[0]); Y.push(a[1]); Z.push(a[2]);
        cx += a[0]; cy += a[1]; cz += a[2];
      });
      for (var t = 0; t + 2 < n; t += 3) { var b = X.length - n + t; I.push(b); J.push(b + 1); K.push(b + 2); }
      var at = apply(part2scene, pose.labels[side]);
      L.x.push(at[0]); L.y.push(at[1]); L.z.push(at[2]);
      L.text.push(p.face + " · " + num(p.area_mm2) + " mm²");
      if (n) { lead.x.push(at[0], cx / n, null); lead.y.push(at[1], cy / n, null); lead.z.push(at[2], cz / n, null); }
    });
    var out = [];
    if (I.length) out.push({ type: "mesh3d", name: "contact patches", x: X, y: Y, z: Z, i: I, j: J, k: K, color: PAL.patch,
                             opacity: 1, flatshading: true, lighting: { ambient: 1, diffuse: 0, specular: 0, fresnel: 0 }, hoverinfo: "name" });
    if (lead.x.length) out.push({ type: "scatter3d", mode: "lines", name: "contact (leader)", x: lead.x, y: lead.y, z: lead.z,
                                  line: { color: "#7a6a00", width: 2 }, hoverinfo: "skip", showlegend: false });
    out.push({ type: "scatter3d", mode: "text", name: "contact areas", x: L.x, y: L.y, z: L.z, text: L.text,
               textfont: { size: 13, color: "#000" }, hoverinfo: "text" });
    return out;
  }

  function tableTrace() {
    var t = V.table;
    if (!t) return [];
    var z = 0;
    return [{ type: "mesh3d", name: "table (z = 0)", x: [t.x[0], t.x[1], t.x[1], t.x[0]], y: [t.y[0], t.y[0], t.y[1], t.y[1]],
              z: [z, z, z, z], i: [0, 0], j: [1, 2], k: [2, 3], color: PAL.table, opacity: 1, flatshading: true,
              lighting: { ambient: 0.95, diffuse: 0.05, specular: 0, fresnel: 0 }, hoverinfo: "name" }];
  }

  function layout(which, frame) {
    var d = V.cameras[which].dir, r = 2.1;
    function axis(t) {
      return { title: { text: t + " (mm)" }, backgroundcolor: "#fafafa", showbackground: true, gridcolor: "#e2e2e2", zerolinecolor: "#bbb" };
    }
    return {
      margin: { l: 0, r: 0, t: 0, b: 0 }, paper_bgcolor: "#ffffff", uirevision: which, showlegend: true,
      legend: { x: 0, y: 1, bgcolor: "rgba(255,255,255,0.75)", font: { size: 11 }, tracegroupgap: 2 },
      scene: sceneAxes({ aspectmode: "data", xaxis: axis("x"), yaxis: axis("y"), zaxis: axis("z"),
               camera: { eye: { x: d[0] * r, y: d[1] * r, z: d[2] * r }, up: { x: 0, y: 0, z: 1 },
                         projection: { type: "orthographic" } } }, frame)
    };
  }
  // a view framed on the part: its bounds in the view's frame and a margin (half its size,
  // at least 10 mm), so that a small part is not a speck between big jaws
  function sceneAxes(scene, frame) {
    if (!frame) return scene;
    var span = [0, 1, 2].map(function (k) { return frame.hi[k] - frame.lo[k]; });
    var m = Math.max(0.5 * Math.max(span[0], span[1], span[2]), 10);
    var lo = frame.lo.map(function (x) { return x - m; }), hi = frame.hi.map(function (x) { return x + m; });
    ["xaxis", "yaxis", "zaxis"].forEach(function (a, k) { scene[a].range = [lo[k], hi[k]]; scene[a].autorange = false; });
    var big = Math.max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]);
    scene.aspectmode = "manual";
    scene.aspectratio = { x: (hi[0] - lo[0]) / big, y: (hi[1] - lo[1]) / big, z: (hi[2] - lo[2]) / big };
    return scene;
  }
  function bounds(m) {
    var lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
    V.part.vertices.forEach(function (p) { var q = apply(m, p); for (var k = 0; k < 3; k++) { lo[k] = Math.min(lo[k], q[k]); hi[k] = Math.max(hi[k], q[k]); } });
    return { lo: lo, hi: hi };
  }
  var CONFIG = { displaylogo: false, responsive: true, toImageButtonOptions: { format: "png", filename: "gripselect-" + V.part.name } };

  function empty(div, text) {
    if (window.Plotly && div.classList.contains("js-plotly-plot")) Plotly.purge(div);
    div.innerHTML = "";
    var p = document.createElement("div");
    p.className = "empty";
    p.textContent = text;
    div.appendChild(p);
    return Promise.resolve();
  }
  function draw(div, traces, which, frame) {
    var e = div.querySelector(".empty");
    if (e) div.removeChild(e);
    return Plotly.react(div, traces, layout(which, frame), CONFIG);
  }

  function drawGrasp() {
    var div = document.getElementById("gs-grasp");
    var pose = graspPose();
    var traces = tableTrace().concat(partTraces(V.part2scene, faceRoles("grasp"), pose ? cand[S.grip].faces : null));
    if (pose) traces = traces.concat(gripperTraces(cand[S.grip], pose.gripper2scene, "")).concat(patchTraces(pose, V.part2scene));
    return draw(div, traces, "grasp");
  }
  function drawClamp() {
    var div = document.getElementById("gs-clamp");
    if (!V.vise) return empty(div, "No vise was given: only the grip was planned.");
    var cp = clampPose();
    if (!cp) {
      var ev = S.clamp != null && cand[S.clamp] ? cand[S.clamp].clamp : null;
      var why = S.clamp == null ? "no clamp was selected (" + V.selection.status + ")"
        : ev && ev.practical ? "clamp #" + S.clamp + " is practical, but no concrete pose was computed (planned without geometry)"
        : "clamp #" + S.clamp + " has no feasible clamp pose" + codesText(ev);
      return empty(div, "Nothing to show in the vise: " + why + ".");
    }
    var c = cand[S.clamp];
    var hits = collisions() || [], ghit = {}, vhit = {};
    hits.forEach(function (h) { ghit[h[0]] = true; vhit[h[1]] = true; });
    var vnames = Object.keys(vhit);
    var groups = [
      { test: function (n) { return isJaw(n) && !vhit[n]; }, name: "vise jaws (" + V.vise + ")", color: PAL.jaw, opacity: 1 },
      { test: function (n) { return !isJaw(n) && !vhit[n]; }, name: "vise bed, parallels", color: PAL.vise, opacity: 1 }
    ];
    if (vnames.length) groups.push({ test: function (n) { return !!vhit[n]; }, name: "colliding: " + vnames.join(", "), color: PAL.collision, opacity: 0.9 });
    var traces = boxTraces(c.vise_boxes, [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], groups);
    var gp = graspPose();
    var withGrip = gp && S.grip !== S.clamp;
    traces = traces.concat(partTraces(cp.part2vise, faceRoles("clamp"), withGrip ? cand[S.grip].faces : null));
    if (withGrip) {
      traces = traces.concat(gripperTraces(cand[S.grip], mmul(cp.part2vise, gp.gripper2part), " at hand-over", ghit));
      traces = traces.concat(patchTraces(gp, cp.part2vise));
    }
    return draw(div, traces, "clamp", bounds(cp.part2vise));
  }

  // -- text ---------------------------------------------------------------------------------------
  function esc(s) {
    return String(s).replace(/[&<>"']/g, function (ch) { return { "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" }[ch]; });
  }
  function num(x) {
    if (x === null || x === undefined) return "–";
    if (typeof x === "number") return Math.abs(x) >= 1e5 || (x !== 0 && Math.abs(x) < 1e-3) ? x.toExponential(3) : String(Math.round(x * 1e4) / 1e4);
    if (typeof x === "boolean") return x ? "yes" : "no";
    return esc(x);
  }
  function codesText(ev) { return ev && ev.codes.length ? " (" + ev.codes.join(", ") + ")" : ""; }
  function value(x) {
    if (Array.isArray(x)) return "[" + x.map(value).join(", ") + "]";
    if (x && typeof x === "object") {
      if (x.position && x.quaternion_xyzw) return "position " + value(x.position) + " mm, quaternion (x, y, z, w) " + value(x.quaternion_xyzw);
      return Object.keys(x).map(function (k) { return esc(k) + ": " + value(x[k]); }).join("; ");
    }
    return num(x);
  }
  function kvTable(obj, skip) {
    var rows = Object.keys(obj || {}).filter(function (k) { return !skip || skip.indexOf(k) < 0; }).map(function (k) {
      return "<tr><th>" + esc(k) + "</th><td>" + value(obj[k]) + "</td></tr>";
    });
    return rows.length ? "<table>" + rows.join("") + "</table>" : '<p class="dim">–</p>';
  }
  function evaluationHtml(role, id, poseIndex) {
    var c = cand[id], d = doc[id];
    var ev = d && d[role];
    var title = role === "grip" ? "As a grip" : "As a clamp";
    if (!ev) return "<h4>" + title + "</h4><p class=\"dim\">no " + (role === "grip" ? "gripper" : "vise") + " was given</p>";
    var st = ev.status || (ev.practical ? "practical" : "failed");
    var h = "<h4>" + title + " (" + esc(ev.device) + "): " + (st === "practical" ? '<span class="ok">practical</span>' :
      st === "not_evaluated" ? '<span class="unposed">not evaluated (best-first stopped)</span>' : '<span class="code">not practical</span>') +
      ", score " + num(ev.score) + "</h4>";
    if (ev.failures.length) {
      h += "<ul>" + ev.failures.map(function (f) {
        return '<li><span class="code">' + esc(f.code) + "</span>" + (f.seed_code ? " (" + f.seed_code + ")" : "") + " " + esc(f.message) + "</li>";
      }).join("") + "</ul>";
    }
    h += "<div class=\"dim\">checks: " + esc(ev.checks.join(", ")) + "</div>";
    var bd = c[role] && c[role].breakdown;
    if (bd && Object.keys(bd).length) h += "<div><b>score breakdown</b>" + kvTable(bd) + "</div>";
    if (ev.poses.length) {
      var k = Math.min(poseIndex, ev.poses.length - 1);
      h += "<div><b>pose " + (k + 1) + " of " + ev.poses.length + "</b>" + kvTable(ev.poses[k]) + "</div>";
    } else {
      h += "<div class=\"dim\">no feasible pose</div>";
    }
    return h;
  }
  function candTitle(id) {
    var c = cand[id];
    return "#" + id + " " + c.faces.join(" & ") + " · " + c.kind + ", " + num(c.width) + " mm";
  }
  function handoverHtml() {
    if (S.grip == null || S.clamp == null || S.grip === S.clamp) return "";
    var h = '<div class="card" id="gs-handover"><h4>At the hand-over: grip #' + S.grip + " with clamp #" + S.clamp + "</h4>";
    var shared = sharedFaces();
    var hits = collisions();
    if (shared.length) {
      h += '<p class="hit">they share face ' + esc(shared.join(", ")) + ": the gripper would hold the face the vise clamps</p>";
    } else if (hits === null) {
      var g = cand[S.grip].grip, c = cand[S.clamp].clamp;
      h += '<p class="dim">nothing to test: ' + (!graspPose() ? "grip #" + S.grip + " has no grasp pose" + codesText(g) : "clamp #" + S.clamp + " has no clamp pose" + codesText(c)) + "</p>";
    } else if (hits.length) {
      h += '<p class="hit">the gripper collides with the vise: ' + hits.map(function (x) { return esc(x[0]) + " hits " + esc(x[1]); }).join(", ") +
        " (drawn red in the clamp view)</p>";
    } else {
      h += '<p class="ok">no collision with the vise at these poses</p>';
    }
    return h + "</div>";
  }
  function details() {
    var box = document.getElementById("gs-details");
    var h = "";
    var refused = refusedShown();
    if (refused.length) {
      h += '<div class="card" id="gs-refused"><h4>Why nothing was selected (' + esc(V.selection.status) + ")</h4>" + refused.map(function (r) {
        return "<p>the best refused candidate: <b>#" + r.candidate + " " + esc(r.faces.join(" & ")) + '</b>: <span class="code">' + esc(r.code) +
          "</span> " + esc(r.message) + "</p>";
      }).join("") + "</div>";
    }
    if (S.grip == null && S.clamp == null) {
      box.innerHTML = h + '<p class="dim">No grip or clamp was selected (' + esc(V.selection.status) + "). Click a candidate to see why it failed.</p>";
      return;
    }
    if (S.grip === S.clamp) {
      h += '<div class="card"><h4>' + esc(candTitle(S.grip)) + "</h4>" + evaluationHtml("grip", S.grip, S.gripPose) + "</div>";
      h += '<div class="card"><h4>&nbsp;</h4>' + evaluationHtml("clamp", S.clamp, S.clampPose) + "</div>";
    } else {
      if (S.grip != null) h += '<div class="card"><h4>grip ' + esc(candTitle(S.grip)) + "</h4>" + evaluationHtml("grip", S.grip, S.gripPose) + "</div>";
      if (S.clamp != null) h += '<div class="card"><h4>clamp ' + esc(candTitle(S.clamp)) + "</h4>" + evaluationHtml("clamp", S.clamp, S.clampPose) + "</div>";
      h += handoverHtml();
    }
    box.innerHTML = h;
  }
  function fillPoses(selectId, labelId, id, role, index) {
    var sel = document.getElementById(selectId), label = document.getElementById(labelId);
    sel.innerHTML = "";
    var c = id != null ? cand[id] : null;
    var ev = c && c[role];
    if (!c) { label.textContent = role === "grip" ? "no grip" : "no clamp"; sel.disabled = true; return; }
    label.textContent = role + " #" + id + " (" + c.faces.join(" & ") + ")" +
      (ev && !ev.poses.length ? (ev.practical ? ": no concrete pose (planned without geometry)" : ": no pose" + codesText(ev)) : "");
    if (!ev || !ev.poses.length) { sel.disabled = true; return; }
    sel.disabled = false;
    ev.poses.forEach(function (p, k) {
      var o = document.createElement("option");
      o.value = String(k);
      o.textContent = "pose " + (k + 1) + "/" + ev.poses.length + (role === "grip" ? ": approach " + num(p.approach_deg) + "°" :
        ": on " + (p.support.join(", ") || "–")) + ", quality " + num(p.quality);
      sel.appendChild(o);
    });
    sel.value = String(Math.min(index, ev.poses.length - 1));
  }

  function showing() {
    var s = document.getElementById("gs-showing");
    var sel = V.selection;
    var isSel = S.grip === sel.grip && S.clamp === sel.clamp;
    var text;
    if (isSel) text = "the selection (" + sel.status + ")";
    else if (S.grip === S.clamp) text = "candidate #" + S.grip;
    else if (S.grip !== sel.grip) text = "grip #" + S.grip + (S.clamp != null ? " with the selected clamp #" + S.clamp : "");
    else text = "clamp #" + S.clamp + (S.grip != null ? " with the selected grip #" + S.grip : "");
    s.textContent = text;
    document.getElementById("gs-reset").style.visibility = isSel ? "hidden" : "visible";
    Array.prototype.forEach.call(document.querySelectorAll("tr.cand"), function (tr) {
      var id = Number(tr.getAttribute("data-cid"));
      tr.classList.toggle("shown", !isSel && (id === S.grip && S.grip !== sel.grip || id === S.clamp && S.clamp !== sel.clamp));
      tr.classList.toggle("shown-grip", !isSel && id === S.grip && S.grip !== sel.grip);
      tr.classList.toggle("shown-clamp", !isSel && id === S.clamp && S.clamp !== sel.clamp);
    });
  }

  function render() {
    fillPoses("gs-grip-pose", "gs-grip-label", S.grip, "grip", S.gripPose);
    fillPoses("gs-clamp-pose", "gs-clamp-label", S.clamp, "clamp", S.clampPose);
    showing();
    details();
    if (!window.Plotly) {
      var msg = "plotly.js did not load: the 3-D views are not available.";
      document.getElementById("gs-grasp").textContent = msg;
      document.getElementById("gs-clamp").textContent = msg;
      return Promise.resolve();
    }
    return Promise.all([drawGrasp(), drawClamp()]);
  }

  // picking a grip shows it against the selected clamp; picking a clamp, with the selected grip
  function pickGrip(id) {
    toSelection();
    S.grip = id; S.gripPose = 0;
    return render();
  }
  function pickClamp(id) {
    toSelection();
    S.clamp = id; S.clampPose = 0;
    return render();
  }
  function inspect(id) { return V.gripper ? pickGrip(id) : pickClamp(id); }
  Array.prototype.forEach.call(document.querySelectorAll("tr.cand"), function (tr) {
    var id = Number(tr.getAttribute("data-cid"));
    tr.addEventListener("click", function (e) {
      var b = e.target.closest ? e.target.closest("button.pick") : null;
      if (b) { if (b.getAttribute("data-role") === "clamp") pickClamp(id); else pickGrip(id); return; }
      inspect(id);
    });
    tr.addEventListener("keydown", function (e) { if (e.target === tr && (e.key === "Enter" || e.key === " ")) { e.preventDefault(); inspect(id); } });
  });

  // -- the table: sort by any column, filter by status and code ---------------------------------
  var tbody = document.querySelector("#gs-cands tbody");
  var sortState = { key: "rank", dir: 1 };
  function sortBy(key, type, dir) {
    var rows = Array.prototype.slice.call(tbody.querySelectorAll("tr.cand"));
    rows.sort(function (a, b) {
      var x = a.getAttribute("data-" + key), y = b.getAttribute("data-" + key);
      if (type === "num") {
        var fx = x === "" ? null : Number(x), fy = y === "" ? null : Number(y);
        if (fx === null || fy === null) return fx === fy ? rankOf(a) - rankOf(b) : fx === null ? 1 : -1;  // blanks last
        return (fx - fy) * dir || rankOf(a) - rankOf(b);
      }
      return x.localeCompare(y, undefined, { numeric: true }) * dir || rankOf(a) - rankOf(b);
    });
    rows.forEach(function (r) { tbody.appendChild(r); });
    sortState = { key: key, dir: dir };
    Array.prototype.forEach.call(document.querySelectorAll("#gs-cands th[data-sort]"), function (th) {
      th.classList.toggle("asc", th.getAttribute("data-sort") === key && dir > 0);
      th.classList.toggle("desc", th.getAttribute("data-sort") === key && dir < 0);
    });
  }
  function rankOf(tr) { return Number(tr.getAttribute("data-rank")); }
  Array.prototype.forEach.call(document.querySelectorAll("#gs-cands th[data-sort]"), function (th) {
    function go() {
      var key = th.getAttribute("data-sort");
      var type = th.getAttribute("data-type");
      // scores sort best first on the first click; the rest ascending
      var first = /score/.test(key) ? -1 : 1;
      sortBy(key, type, sortState.key === key ? -sortState.dir : first);
    }
    th.addEventListener("click", go);
    th.addEventListener("keydown", function (e) { if (e.key === "Enter" || e.key === " ") { e.preventDefault(); go(); } });
  });
  function applyFilter() {
    var st = document.getElementById("gs-filter-status").value, code = document.getElementById("gs-filter-code").value;
    var rows = tbody.querySelectorAll("tr.cand"), shown = 0;
    Array.prototype.forEach.call(rows, function (tr) {
      var ok = (!st || tr.getAttribute("data-grip") === st || tr.getAttribute("data-clamp") === st) &&
               (!code || tr.getAttribute("data-codes").split(" ").indexOf(code) >= 0);
      tr.hidden = !ok;
      if (ok) shown++;
    });
    document.getElementById("gs-filter-count").textContent = shown + " of " + rows.length + " shown";
  }
  if (tbody) {
    document.getElementById("gs-filter-status").addEventListener("change", applyFilter);
    document.getElementById("gs-filter-code").addEventListener("change", applyFilter);
    applyFilter();
    sortBy("rank", "num", 1);
  }
  document.getElementById("gs-reset").addEventListener("click", function () { toSelection(); render(); });
  var fileColors = document.getElementById("gs-file-colors");
  if (fileColors) fileColors.addEventListener("change", function (e) { S.fileColors = e.target.checked; render(); });
  document.getElementById("gs-grip-pose").addEventListener("change", function (e) { S.gripPose = Number(e.target.value); render(); });
  document.getElementById("gs-clamp-pose").addEventListener("change", function (e) { S.clampPose = Number(e.target.value); render(); });

  window.gripselect = { view: V, plan: D, state: S, inspect: inspect, pickGrip: pickGrip, pickClamp: pickClamp,
                        collisions: collisions, sortBy: sortBy, reset: function () { toSelection(); return render(); } };
  render().then(function () {
    window.gripselectReady = true;
    document.documentElement.setAttribute("data-gripselect-ready", "1");
  }, function (err) {
    window.gripselectReady = true;
    console.error("gripselect: drawing failed: " + err);
  });
})();
