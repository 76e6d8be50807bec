"""Invariants of the whole pipeline, as seeded, bounded hypothesis property tests.

1. A rigid motion of the part (rotation + translation) gives the same candidates (widths
   equal, centres and axes moved by it), the same failures, scores and selection, and
   the selected grasp and clamp poses moved by it: ``gripper2part' = M · gripper2part``
   (up to the gripper's half-turn symmetry about its approach axis, which swaps the two
   fingers).  ``rest_on`` is a face name, so the part lies the same way on the table.
2. The same part written in inches and read with ``units="in"``, or written in mm and
   read with ``units="mm"``, gives the same plan.
3. Renaming every face, loop, edge, surface, shell, curve and point of a flat file
   consistently gives the same plan (names mapped); shuffling the records of every
   section as well gives the same geometric result (candidate numbers follow the face
   order, so candidates are compared by geometry).
4. Runs are deterministic: two runs in one process, and a fresh process with another
   hash seed, print byte-identical JSON except the timings.

Tolerances: coordinates are compared at 1e-4 mm and scores at 1e-6 relative: a rotated
part's coordinates differ from the original's by float rounding (~1e-13 mm), but the
contact overlaps are cut by shapely on a 1e-5 mm grid in the contact frame
(``grid_size``), so their centres move by up to ~1e-5 mm and areas by ~1e-8 relative.
Shrinking is off: a failing example is reported as found (shrinking a plan takes minutes).
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, assume, example, given, settings
from hypothesis import strategies as st

from flatgen import prism
from gripselect.devices import load_gripper, load_vise
from gripselect.planner import plan
from gripselect.readers import read_part
from gripselect.readers.flatfile import parse_flat
from gripselect.report.jsonout import dumps, plan_to_dict

DATA = Path(__file__).parent / "data"
GRIPPER = load_gripper(DATA / "test-gripper.toml")
VISE = load_vise(DATA / "test-vise.toml")
LIN = 1e-4  # mm: ten cells of shapely's 1e-5 mm grid
REL = 1e-6  # scores

PROPERTY = settings(max_examples=8, deadline=None, derandomize=True, database=None,
                    phases=[Phase.explicit, Phase.generate], suppress_health_check=[HealthCheck.too_slow])

# parts: (profile (x, z) CCW, height along y, holes (cx, cz, r)), mm; sized for the test
# gripper (0–85 mm) and vise (14–30 mm).  The box's faces are exactly pad-sized (20 mm).
PARTS = {
    "box": ([(0, 0), (30, 0), (30, 25), (0, 25)], 20, []),
    "l-hole": ([(0, 0), (40, 0), (40, 10), (12, 10), (12, 25), (0, 25)], 20, [(6, 5, 2.5)]),
    "plate": ([(0, 0), (50, 0), (50, 20), (0, 20)], 28, [(25, 10, 5), (8, 10, 2)]),
    "tee": ([(10, 0), (22, 0), (22, 18), (32, 18), (32, 26), (0, 26), (0, 18), (10, 18)], 24, []),
}


@st.composite
def rigid_motions(draw):
    """(R (3, 3), T (3,)): a rotation from a random unit quaternion and a translation."""
    q = np.array([draw(st.floats(-1, 1)) for _ in range(4)])
    assume(np.linalg.norm(q) > 0.2)
    x, y, z, w = q / np.linalg.norm(q)
    R = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])
    T = np.array([draw(st.floats(-500, 500)) for _ in range(3)])
    return R, T


def _run(part, rest_on):
    return plan(part, gripper=GRIPPER, vise=VISE, rest_on=rest_on)


def _score(p, cid, grips=True):
    return (p.grip_scores if grips else p.clamp_scores)[cid].value


def _close(a, b, rel=REL):
    return math.isclose(a, b, rel_tol=rel, abs_tol=1e-9)


#: the gripper and the vise are symmetric under a half turn about their z axis (the fingers
#: or jaws swap): a pose and the pose turned so are the same grasp
HALF_TURN = np.diag([-1.0, -1.0, 1.0, 1.0])


def _same_pose(expected, got, lin=LIN):
    return any(np.allclose(expected @ flip, got, atol=lin, rtol=0) for flip in (np.eye(4), HALF_TURN))


def assert_same_plan(a, b, M=np.eye(4), names=None, lin=LIN, rel=REL):
    """Plans ``a`` and ``b`` (of the part moved by M, its names mapped by ``names``) agree,
    candidate by candidate, in order (coordinates within ``lin`` mm, scores within
    ``rel``)."""
    names = names or {}
    R, T = M[:3, :3], M[:3, 3]
    assert len(a.candidates) == len(b.candidates)
    for ca, cb in zip(a.candidates, b.candidates):
        assert tuple(names.get(f, f) for f in ca.faces) == cb.faces
        assert ca.kind == cb.kind
        assert ca.width == pytest.approx(cb.width, abs=lin)
        np.testing.assert_allclose(R @ ca.center + T, cb.center, atol=lin)
        assert abs(abs(float((R @ ca.axis) @ cb.axis)) - 1) < 1e-9
        assert ca.overlap_area == pytest.approx(cb.overlap_area, rel=rel, abs=1e-4)
        for ea, eb, grips in ((a.grips[ca.id - 1], b.grips[cb.id - 1], True), (a.clamps[ca.id - 1], b.clamps[cb.id - 1], False)):
            assert ea.codes == eb.codes, (ca.faces, ea.codes, eb.codes)
            assert ea.practical == eb.practical
            assert _close(_score(a, ca.id, grips), _score(b, cb.id, grips), rel), (ca.faces, _score(a, ca.id, grips), _score(b, cb.id, grips))
    sa, sb = a.selection, b.selection
    assert sa.status == sb.status
    for which, evals_a, evals_b, pose_a, pose_b, grips in (
        ("grip", a.grips, b.grips, sa.grip_pose, sb.grip_pose, True),
        ("clamp", a.clamps, b.clamps, sa.clamp_pose, sb.clamp_pose, False),
    ):
        ia, ib = getattr(sa, which), getattr(sb, which)
        assert (ia is None) == (ib is None)
        if ia is None:
            continue
        if ia != ib:
            # a tie in exact arithmetic that float noise broke the other way: equal scores
            assert _close(_score(a, ia, grips), _score(b, ib, grips), rel), (which, ia, ib)
            continue
        if pose_a is None or pose_b is None:
            assert pose_a == pose_b
            continue
        pa, pb = evals_a[ia - 1].poses[pose_a], evals_b[ib - 1].poses[pose_b]
        frame_a = pa.gripper2part if grips else pa.vise2part
        frame_b = pb.gripper2part if grips else pb.vise2part
        assert _same_pose(M @ frame_a, frame_b, lin), f"{which} pose\n{M @ frame_a}\n{frame_b}"


# -- 1. rigid motions ------------------------------------------------------------------------------


# found by hypothesis 6.177: a pad cell's centre fell exactly on the L's edge at z = 7.5
# and float noise decided whether it counted, so the pad at 0° sat elsewhere once turned
# (82.48 against 85.02; poses.CELL_SHRINK)
L_HOLE_TURNED = (np.array([[5.73851825e-01, -4.64383820e-88, -8.18959146e-01], [4.64383820e-88, 1.0, -2.41643699e-88],
                           [8.18959146e-01, -2.41643699e-88, 5.73851825e-01]]),
                 np.array([495.8212918, -21.34596376, -222.83598024]))


@PROPERTY
@example(name="l-hole", motion=L_HOLE_TURNED)
@given(name=st.sampled_from(sorted(PARTS)), motion=rigid_motions())
def test_rigid_motion_moves_the_plan_with_the_part(name, motion):
    R, T = motion
    profile, height, holes = PARTS[name]
    a = _run(parse_flat(prism(profile, height, holes=holes), units="mm"), "f1")
    b = _run(parse_flat(prism(profile, height, holes=holes, rotation=R, translation=T), units="mm"), "f1")
    M = np.eye(4)
    M[:3, :3], M[:3, 3] = R, T
    assert_same_plan(a, b, M)


def _box_stl(R, T, path: Path) -> Path:
    import trimesh

    mesh = trimesh.creation.box(extents=(30, 20, 25))
    V = np.asarray(mesh.vertices) @ R.T + T
    trimesh.Trimesh(V, np.asarray(mesh.faces), process=False).export(path)
    return path


@settings(max_examples=3, deadline=None, derandomize=True, database=None, phases=[Phase.explicit, Phase.generate])
@given(motion=rigid_motions())
def test_rigid_motion_of_a_mesh(tmp_path_factory, motion):
    """The same for an STL box: its regions r1… are named by triangle order, which a
    motion keeps, so the plan compares candidate by candidate."""
    R, T = motion
    d = tmp_path_factory.mktemp("rigid")
    a_part = read_part(_box_stl(np.eye(3), np.zeros(3), d / "a.stl"))
    bottom = next(f.name for f in a_part.faces if f.kind == "plane" and f.normal[2] < -0.99)
    a = _run(a_part, bottom)
    b = _run(read_part(_box_stl(R, T, d / "b.stl")), bottom)
    M = np.eye(4)
    M[:3, :3], M[:3, 3] = R, T
    assert_same_plan(a, b, M)


def test_rigid_motion_of_a_solid_of_revolution_keeps_its_candidates_up_to_symmetry():
    """A solid of revolution (a round bar) counts its closing directions about the axis
    from a part axis (contacts._reference: every direction is the same by symmetry, so
    the geometry gives none): after a rotation they are other lines across the bar,
    with the same widths and scores."""
    from test_fuzz import _BOSS

    from scipy.spatial.transform import Rotation

    a = _run(parse_flat(_BOSS, units="mm"), "f2")
    R = Rotation.from_euler("xyz", [20, 35, 50], degrees=True).as_matrix()
    b = _run(parse_flat(_move_flat_text(_BOSS, R, np.array([5.0, -7.0, 11.0])), units="mm"), "f2")
    across_a = [c for c in a.candidates if c.faces == ("f1", "f1")]
    across_b = [c for c in b.candidates if c.faces == ("f1", "f1")]
    assert len(across_a) == len(across_b) == 4
    assert [c.width for c in across_a] == pytest.approx([c.width for c in across_b])
    assert sorted(_score(a, c.id) for c in across_a) == pytest.approx(sorted(_score(b, c.id) for c in across_b), rel=REL)
    for c in across_a + across_b:  # every closing direction square to the bar's axis
        assert abs(float(c.axis @ (R if c in across_b else np.eye(3)) @ [0, 0, 1])) < 1e-9


def _boss_on_plate(R=None, T=(0.0, 0.0, 0.0)):
    """A 60 × 40 × 10 mm plate with a Ø16 × 15 mm boss off its centre (at x 15, y 20),
    built with OCCT, moved by (R, T)."""
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Fuse
    from OCP.BRepBuilderAPI import BRepBuilderAPI_Transform
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox, BRepPrimAPI_MakeCylinder
    from OCP.gp import gp_Ax2, gp_Dir, gp_Pnt, gp_Trsf

    plate = BRepPrimAPI_MakeBox(60.0, 40.0, 10.0).Shape()
    boss = BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(15, 20, 10), gp_Dir(0, 0, 1)), 8.0, 15.0).Shape()
    shape = BRepAlgoAPI_Fuse(plate, boss).Shape()
    if R is None:
        return shape
    trsf = gp_Trsf()  # a rigid motion keeps the planes and the cylinder analytic
    M = np.hstack([np.asarray(R, dtype=float), np.asarray(T, dtype=float)[:, None]])
    trsf.SetValues(*[float(x) for x in M.ravel()])
    return BRepBuilderAPI_Transform(shape, trsf, True).Shape()


def test_rigid_motion_turns_the_closing_directions_across_a_boss_with_the_part(tmp_path):
    """A boss off the part's centre: the closing directions across it are counted from
    the direction towards the centroid, so a rigid motion gives the same candidates,
    moved, and the same plan (contacts._reference).  Coordinates agree within 0.01 mm
    and scores within 1e-4: OCCT tessellates the circle where the boss meets the plate
    a little differently in the moved frame, so the plate's top face moves by ~1e-3 mm."""
    pytest.importorskip("OCP")
    from scipy.spatial.transform import Rotation
    from test_step_reader import write_step

    R = Rotation.from_euler("zyx", [30, 25, 40], degrees=True).as_matrix()
    T = np.array([12.0, -30.0, 7.5])
    a_part = read_part(write_step(_boss_on_plate(), tmp_path / "a.step"))
    b_part = read_part(write_step(_boss_on_plate(R, T), tmp_path / "b.step"))
    bottom = next(f.name for f in a_part.faces if f.kind == "plane" and f.normal[2] < -0.99)
    a, b = _run(a_part, bottom), _run(b_part, bottom)
    assert sum(c.kind == "cylinder" for c in a.candidates) == 4
    M = np.eye(4)
    M[:3, :3], M[:3, 3] = R, T
    assert_same_plan(a, b, M)


def _move_flat_text(text: str, R, T) -> str:
    """A flat file's points, planes, cylinders and circles moved by (R, T)."""
    def vec(s):
        return np.array([float(x) for x in s.split(",")])

    def fmt(v):
        return ", ".join(repr(float(x)) for x in v)

    out = []
    for line in text.splitlines():
        if m := re.match(r"(\s*P\d+; )(.*) \.$", line):
            line = f"{m.group(1)}{fmt(R @ vec(m.group(2)) + T)} ."
        elif m := re.match(r"(\s*S\d+; CYLINDER; )(.*); (.*); (.*); (OUT|IN) \.$", line):
            line = f"{m.group(1)}{fmt(R @ vec(m.group(2)) + T)}; {fmt(R @ vec(m.group(3)))}; {m.group(4)}; {m.group(5)} ."
        elif m := re.match(r"(\s*C\d+; CIRCLE; )(.*); (.*); (.*) \.$", line):
            line = f"{m.group(1)}{fmt(R @ vec(m.group(2)) + T)}; {fmt(R @ vec(m.group(3)))}; {m.group(4)} ."
        elif m := re.match(r"(\s*S\d+; PLANE; )(.*); (.*) \.$", line):
            n = R @ vec(m.group(2))
            line = f"{m.group(1)}{fmt(n)}; {float(m.group(3)) + float(n @ T)!r} ."
        out.append(line)
    return "\n".join(out) + "\n"


# -- 2. inches and millimetres ----------------------------------------------------------------------


@st.composite
def inch_parts(draw):
    """(profile, height, holes) in inches: an L or a plate with a hole, 0.5–3 in."""
    a = draw(st.floats(1.0, 3.0))
    c = draw(st.floats(0.6, 1.1))
    h = draw(st.floats(0.5, 1.2))
    if draw(st.booleans()):
        t = draw(st.floats(0.2, 0.45)) * c
        w = draw(st.floats(0.25, 0.5)) * a
        return [(0, 0), (a, 0), (a, t), (w, t), (w, c), (0, c)], h, []
    r = draw(st.floats(0.05, 0.2)) * c
    return [(0, 0), (a, 0), (a, c), (0, c)], h, [(a / 2, c / 2, r)]


@PROPERTY
@given(spec=inch_parts(), rest_on=st.sampled_from(["f1", "auto"]))
def test_inches_and_millimetres_give_the_same_plan(spec, rest_on):
    profile, h, holes = spec
    mm = 25.4
    in_text = prism(profile, h, holes=holes)
    mm_text = prism([(x * mm, z * mm) for x, z in profile], h * mm, holes=[(x * mm, z * mm, r * mm) for x, z, r in holes])
    a = _run(parse_flat(in_text, units="in"), rest_on)
    b = _run(parse_flat(mm_text, units="mm"), rest_on)
    assert a.part.units == "in" and b.part.units == "mm"
    assert a.part.volume == pytest.approx(b.part.volume, rel=1e-12)
    assert_same_plan(a, b)


# -- 3. renaming -------------------------------------------------------------------------------------

_NAME_TOKEN = re.compile(r"\b(?:loop|[fesSCPv])\d+\b")
_IDENT = st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,7}", fullmatch=True)


@st.composite
def renamings(draw, text: str):
    """A consistent renaming of a flat file's names: faces, loops, edges, surfaces,
    shells and curves get fresh unique identifiers; points Pn and their vertices vn a
    permutation of their numbers.  Returns (new text, old → new face names)."""
    tokens = sorted(set(_NAME_TOKEN.findall(text)), key=lambda t: (re.sub(r"\d", "", t), int(re.sub(r"\D", "", t))))
    points = sorted({int(t[1:]) for t in tokens if t[0] in "Pv"})
    perm = draw(st.permutations(points))
    others = [t for t in tokens if t[0] not in "Pv"]
    fresh = draw(st.lists(_IDENT.filter(_free_name), min_size=len(others), max_size=len(others), unique_by=str.lower))
    mapping = dict(zip(others, fresh))
    mapping.update({f"P{i}": f"P{j}" for i, j in zip(points, perm)})
    mapping.update({f"v{i}": f"v{j}" for i, j in zip(points, perm)})
    new = _NAME_TOKEN.sub(lambda m: mapping[m.group(0)], text)
    return new, {k: v for k, v in mapping.items() if re.fullmatch(r"f\d+", k)}


def _free_name(name: str) -> bool:
    """A fresh name must not be an original name, nor read as a direction or a keyword by
    ``rest_on`` (a face named ``z`` cannot be rested on by name: ``z`` is the direction)."""
    from gripselect.world import parse_direction

    return (not re.fullmatch(r"(?:loop|[fesSCPv])\d+", name) and parse_direction(name) is None
            and name.lower() not in ("auto", "all"))


def _with_names(profile, height, holes, data):
    text = prism(profile, height, holes=holes)
    new, faces = data.draw(renamings(text))
    return text, new, faces


@PROPERTY
@given(name=st.sampled_from(sorted(PARTS)), data=st.data())
def test_renaming_gives_the_same_plan(name, data):
    profile, height, holes = PARTS[name]
    text, new, faces = _with_names(profile, height, holes, data)
    a = _run(parse_flat(text, units="mm"), "f1")
    b = _run(parse_flat(new, units="mm"), faces["f1"])
    assert [f.name for f in b.part.faces] == [faces[f.name] for f in a.part.faces]
    assert_same_plan(a, b, names=faces)


def _shuffle_sections(text: str, rng) -> str:
    """Shuffle the records inside every record section (one record per line here)."""
    out, block = [], []
    for line in text.splitlines():
        if line.strip().startswith("/") or not line.strip() or "=" in line:
            if block:
                rng.shuffle(block)
                out += block
                block = []
            out.append(line)
        else:
            block.append(line)
    return "\n".join(out + block) + "\n"


def _geometry_key(p, c):
    """A candidate by geometry: width, centre and closing line (mm, rounded)."""
    axis = np.asarray(c.axis) * (1 if next(x for x in c.axis if abs(x) > 1e-9) > 0 else -1)
    return (round(c.width, 4), *np.round(c.center, 4), *np.round(axis, 6), c.kind)


@PROPERTY
@given(name=st.sampled_from(sorted(PARTS)), data=st.data(), seed=st.integers(0, 2**16))
def test_renaming_and_reordering_gives_the_same_geometric_result(name, data, seed):
    profile, height, holes = PARTS[name]
    text, new, faces = _with_names(profile, height, holes, data)
    new = _shuffle_sections(new, np.random.default_rng(seed))
    a = _run(parse_flat(text, units="mm"), "f1")
    b = _run(parse_flat(new, units="mm"), faces["f1"])

    def table(p):
        return {_geometry_key(p, c): (tuple(sorted(p.grips[c.id - 1].codes)), round(p.grip_scores[c.id].value, 4),
                                      tuple(sorted(p.clamps[c.id - 1].codes)), round(p.clamp_scores[c.id].value, 4),
                                      tuple(sorted(faces.get(f, f) for f in c.faces)) if p is a else tuple(sorted(c.faces)))
                for c in p.candidates}

    ta, tb = table(a), table(b)
    assert ta.keys() == tb.keys()
    for k in ta:
        assert ta[k] == tb[k], k
    sa, sb = a.selection, b.selection
    assert sa.status == sb.status
    for which, grips in (("grip", True), ("clamp", False)):
        ia, ib = getattr(sa, which), getattr(sb, which)
        assert (ia is None) == (ib is None)
        if ia is not None:
            # the same score; the same geometry unless candidates tie (then the numbering decides)
            assert _close(_score(a, ia, grips), _score(b, ib, grips))
            tied = {_geometry_key(a, c) for c in a.candidates
                    if (a.grips if grips else a.clamps)[c.id - 1].practical and _close(_score(a, c.id, grips), _score(a, ia, grips))}
            assert _geometry_key(b, b.candidate(ib)) in tied


# -- 4. determinism ----------------------------------------------------------------------------------


def _without_timings(text: str) -> str:
    doc = json.loads(text)
    doc.pop("timings_s", None)
    return json.dumps(doc, indent=2)


@PROPERTY
@given(name=st.sampled_from(sorted(PARTS)), rest_on=st.sampled_from(["f1", "auto", None]))
def test_two_runs_print_the_same_json(name, rest_on):
    profile, height, holes = PARTS[name]
    text = prism(profile, height, holes=holes)
    runs = [dumps(plan_to_dict(_run(parse_flat(text, units="mm"), rest_on))) for _ in range(2)]
    assert _without_timings(runs[0]) == _without_timings(runs[1])


def _det_inputs(d: Path) -> list[tuple[Path, list[str]]]:
    """(file, CLI arguments): a flat part with holes, an STL and (with OCP) a STEP part."""
    import trimesh

    flat = d / "plate.flat"
    flat.write_text(prism(*PARTS["plate"][:2], holes=PARTS["plate"][2]))
    stl = d / "ring.stl"
    trimesh.creation.annulus(r_min=4, r_max=12, height=20, sections=32).export(stl)
    out = [(flat, ["--units", "mm", "--rest-on", "auto"]), (stl, ["--rest-on", "auto"])]
    try:
        from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox
        from OCP.gp import gp_Pnt
        from OCP.STEPControl import STEPControl_AsIs, STEPControl_Writer

        from gripselect.readers import step as step_reader
    except ImportError:
        return out
    step = d / "box.step"
    with step_reader._captured_messages():
        w = STEPControl_Writer()
        w.Transfer(BRepPrimAPI_MakeBox(gp_Pnt(0, 0, 0), 30, 20, 25).Shape(), STEPControl_AsIs)
        w.Write(str(step))
    return out + [(step, ["--rest-on", "auto"])]


def test_a_fresh_process_prints_the_same_json(tmp_path):
    """In this process and in a fresh one with another hash seed (set and dict order of
    strings changes): byte-identical JSON but for the timings."""
    from typer.testing import CliRunner

    from gripselect.cli import app

    inputs = _det_inputs(tmp_path)
    devices = ["--gripper", str(DATA / "test-gripper.toml"), "--vise", str(DATA / "test-vise.toml"), "--json"]
    runner = CliRunner()
    here = {}
    for path, args in inputs:
        r = runner.invoke(app, ["plan", str(path), *args, *devices])
        assert r.exit_code in (0, 1), r.output
        here[path] = _without_timings(r.stdout)
    script = (
        "import sys, json\n"
        "from typer.testing import CliRunner\n"
        "from gripselect.cli import app\n"
        "runs = json.loads(sys.argv[1])\n"
        "out = [CliRunner().invoke(app, run).stdout for run in runs]\n"
        "sys.stdout.write(json.dumps(out))\n"
    )
    runs = [["plan", str(path), *args, *devices] for path, args in inputs]
    env = dict(os.environ, PYTHONHASHSEED="12345" if os.environ.get("PYTHONHASHSEED") != "12345" else "54321")
    proc = subprocess.run([sys.executable, "-c", script, json.dumps(runs)], capture_output=True, text=True, env=env,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    there = json.loads(proc.stdout)
    for (path, _), text in zip(inputs, there):
        assert _without_timings(text) == here[path], path.name
