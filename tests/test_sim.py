"""The MuJoCo lift-and-shake check (gripselect.sim): physics with known answers, the
collision pieces and their cache, determinism, and ``gripselect verify`` through its
entry point.

Physics truth (closed forms, each with the margin it needs and why):

- A box held at its centroid by two pads slips when 2 μ F < m (g + a): the slip force
  is F* = m g / (2 μ) hanging still, and the shake (±15 mm at 3 Hz: a = 5.3 m/s²)
  raises it by (g + a) / g = 1.54.  So 0.8 F* must fail (it cannot even be lifted) and
  2.2 F* must hold (43 % above what the shake needs).
- A heavy bar held 50 mm off its centre of mass must resist the torque m g d with the
  pads' torsional friction (uniform-pressure patch: 2 μ F ρ, ρ = 0.383 × 20 mm for a
  20 mm square pad).  ``mechanics.holding`` gives the force that just holds; at a third
  of it the bar turns, at twice it holds.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from flatgen import box, prism
from gripselect import plan
from gripselect.cli import app
from gripselect.devices import load_gripper
from gripselect.geometry import compose, invert
from gripselect.mechanics import G, holding
from gripselect.sim import DEFAULT_SETTINGS, PlanFileError, VerifyResult, verify_plan, verify_pose
from gripselect.sim.decompose import convex_pieces

DATA = Path(__file__).parent / "data"
TEST_GRIPPER = DATA / "test-gripper.toml"
runner = CliRunner()


@pytest.fixture(autouse=True)
def _cache(tmp_path, monkeypatch):
    monkeypatch.setenv("GRIPSELECT_CACHE", str(tmp_path / "cache"))


@pytest.fixture(scope="module")
def gripper():
    return load_gripper(TEST_GRIPPER)


def _flat(tmp_path, text, name) -> Path:
    path = tmp_path / f"{name}.flat"
    path.write_text(text)
    return path


# -- physics with known answers ------------------------------------------------------------


@pytest.mark.extra("sim")
def test_box_holds_above_the_slip_force_and_slips_below(tmp_path, gripper):
    # a 60 × 50 × 40 mm steel box (0.94 kg), gripped across its 60 mm at the centroid
    part = _flat(tmp_path, box(60, 50, 40, name="box"), "box")
    p = plan(part, gripper=gripper, rest_on="-z", units="mm", material="steel")
    mass = p.part.volume * 1e-9 * 7850
    f_star = mass * G / (2 * gripper.friction)
    below, above = verify_plan(p, force=0.8 * f_star)[0], verify_plan(p, force=2.2 * f_star)[0]
    assert not below.held and below.reason in ("dropped", "slipped"), below
    assert below.phase in ("lift", "shake-x", "shake-y", "shake-z"), below
    assert above.held, above
    assert above.slip_mm < 1.0 and above.rotation_deg < 1.0, above
    # the mechanics agree: the analytic force for gravity plus the shake lies between
    assert 0.8 * f_star < above.force_needed < 2.2 * f_star
    assert above.force_needed == pytest.approx(mass * (G + DEFAULT_SETTINGS.shake_accel) / (2 * gripper.friction), rel=0.02)


def _bar_grasp(p, offset):
    """Gripper from straight above, closing across the bar's 20 mm, ``offset`` mm along it
    from the centre of mass, the pad centre 10 mm below the top."""
    p2w = np.asarray(p.placement.part2world)
    com_w = p2w[:3, :3] @ p.part.centroid + p2w[:3, 3]
    top = float((p.part.vertices @ p2w[:3, :3].T + p2w[:3, 3])[:, 2].max())
    g2w = np.eye(4)
    g2w[:3, 0], g2w[:3, 1], g2w[:3, 2] = (-1, 0, 0), (0, 1, 0), (0, 0, -1)
    g2w[:3, 3] = (com_w[0] + offset, com_w[1], top - 10.0)
    return compose(invert(p2w), g2w)


@pytest.mark.extra("sim")
def test_off_centre_heavy_bar_turns_at_low_force_and_holds_at_high(tmp_path, gripper):
    # a 150 × 20 × 30 mm steel bar (0.71 kg) lying on the table, gripped 50 mm off centre
    part = _flat(tmp_path, box(150, 20, 30, name="bar"), "bar")
    p = plan(part, gripper=gripper, rest_on="-z", units="mm", material="steel")
    g2p = _bar_grasp(p, 50.0)
    # the analytic force for gravity plus the shake, from the two 20 × 20 mm patches
    from shapely.geometry import box as rect

    c2p = np.eye(4)
    c2p[:3, 0], c2p[:3, 1], c2p[:3, 2] = (1, 0, 0), (0, 1, 0), (0, 0, 1)
    c2p[:3, 3] = g2p[:3, 3]
    patch = rect(-10, -10, 10, 10)
    mass = p.part.volume * 1e-9 * 7850
    needed = holding((patch, patch), c2p, p.part.centroid, mass, friction=gripper.friction, force=1.0,
                     up=np.array([0.0, 0.0, 1.0]), acceleration=DEFAULT_SETTINGS.shake_accel).force_needed
    assert 25 < needed < 60  # the torque needs far more than the weight alone (2.8 N)
    common = dict(opening=20.0, part2world=p.placement.part2world, density=7850.0)
    low = verify_pose(p.part, gripper, g2p, force=needed / 3, **common)
    high = verify_pose(p.part, gripper, g2p, force=2 * needed, **common)
    assert not low.held and low.reason in ("rotated", "slipped", "dropped"), low
    assert high.held, high
    assert high.rotation_deg < 2.0, high
    # the same bar gripped at its centre holds at the low force
    centred = verify_pose(p.part, gripper, _bar_grasp(p, 0.0), force=needed / 3, **common)
    assert centred.held, centred


@pytest.mark.extra("sim")
def test_determinism(tmp_path, gripper):
    part = _flat(tmp_path, prism([(0, 0), (50, 0), (50, 8), (8, 8), (8, 40), (0, 40)], 30, name="L"), "L")
    p = plan(part, gripper=gripper, rest_on="auto", units="mm")
    first = [r.to_dict() for r in verify_plan(p, top=2)]
    again = [r.to_dict() for r in verify_plan(p, top=2)]
    assert first == again
    assert len(first) == 2 and all(isinstance(r["held"], bool) for r in first)


# -- collision geometry and its cache ----------------------------------------------------------


@pytest.mark.extra("sim")
def test_convex_part_is_its_hull_and_l_bracket_is_cached(tmp_path, gripper):
    from gripselect.readers.flatfile import parse_flat

    cube = parse_flat(box(20, 20, 20), units="mm")
    pieces, how = convex_pieces(cube)
    assert how == "hull" and len(pieces) == 1 and len(pieces[0]) == 8
    bracket = parse_flat(prism([(0, 0), (50, 0), (50, 8), (8, 8), (8, 40), (0, 40)], 30), units="mm")
    pieces, how = convex_pieces(bracket)
    assert how == "shell" and len(pieces) >= 8
    # every piece lies within the part's bounds, and the pieces cover its whole surface
    lo, hi = np.asarray(bracket.bounds)
    assert all(np.all(pc >= lo - 1e-9) and np.all(pc <= hi + 1e-9) for pc in pieces)
    cached, how2 = convex_pieces(bracket)
    assert how2 == "shell (cache)"
    assert all(np.array_equal(a, b) for a, b in zip(pieces, cached))
    assert len(list((tmp_path / "cache" / "shell").glob("*.npz"))) == 1
    # CoACD on request, cached separately
    pieces_c, how_c = convex_pieces(bracket, method="coacd")
    assert how_c == "coacd" and len(pieces_c) >= 2
    assert convex_pieces(bracket, method="coacd")[1] == "coacd (cache)"


def test_import_of_sim_is_light():
    code = ("import sys, gripselect.sim, gripselect.sim.planfile; "
            "assert 'mujoco' not in sys.modules and 'coacd' not in sys.modules, sorted(sys.modules); print('light')")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "light"


# -- the CLI ------------------------------------------------------------------------------------


@pytest.fixture
def planned(tmp_path):
    part = _flat(tmp_path, box(40, 30, 20, name="block"), "block")
    out = tmp_path / "plan.json"
    r = runner.invoke(app, ["plan", str(part), "-g", str(TEST_GRIPPER), "--rest-on", "-z", "--units", "mm", "-o", str(out)])
    assert r.exit_code == 0, r.output
    return part, out


@pytest.mark.extra("sim")
def test_cli_verify_json_through_entry_point(planned, tmp_path):
    part, plan_json = planned
    exe = Path(sys.executable).with_name("gripselect")
    env = {**os.environ, "GRIPSELECT_CACHE": str(tmp_path / "cache")}
    r = subprocess.run([str(exe), "verify", str(part), str(plan_json), "--units", "mm", "--top", "2", "--json"],
                       capture_output=True, text=True, timeout=300, env=env)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["schema"] == "gripselect.verify/1" and doc["held"] is True
    assert doc["gripper"] == "test-gripper" and doc["rests_on"]
    tests = doc["verification"]
    assert len(tests) == 2
    for t in tests:
        assert t["held"] is True and t["reason"] == "held"
        assert 0 <= t["slip_mm"] < 1 and 0 <= t["rotation_deg"] < 1
    assert tests[0]["candidate"] == json.loads(plan_json.read_text())["selection"]["grip"]["candidate"]
    # deterministic across processes: the same bytes again
    again = subprocess.run([str(exe), "verify", str(part), str(plan_json), "--units", "mm", "--top", "2", "--json"],
                           capture_output=True, text=True, timeout=300, env=env)
    assert again.stdout == r.stdout
    # the table, and exit 1 when a grasp fails (a gripper too weak for a tungsten block)
    r = runner.invoke(app, ["verify", str(part), str(plan_json), "--units", "mm"])
    assert r.exit_code == 0 and "lift-and-shake" in r.stdout and "held" in r.stdout


@pytest.mark.extra("sim")
def test_cli_verify_exit_1_when_a_grasp_fails(tmp_path):
    part = _flat(tmp_path, box(60, 50, 40, name="heavy"), "heavy")
    weak = tmp_path / "weak.toml"
    weak.write_text(TEST_GRIPPER.read_text().replace('grip = "50 N"', 'grip = "5 N"').replace('name = "test-gripper"', 'name = "weak"'))
    out = tmp_path / "plan.json"
    r = runner.invoke(app, ["plan", str(part), "-g", str(TEST_GRIPPER), "--rest-on", "-z", "--units", "mm", "--density", "15000", "-o", str(out)])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["verify", str(part), str(out), "--units", "mm", "--gripper", str(weak), "--json"])
    assert r.exit_code == 1, r.output
    t = json.loads(r.stdout)["verification"][0]
    assert t["held"] is False and t["reason"] in ("dropped", "slipped") and t["force_N"] == 5.0


@pytest.mark.extra("sim")
def test_plan_verify_json_follows_the_schema(planned):
    from gripselect.report import validate

    part, _ = planned
    r = runner.invoke(app, ["plan", str(part), "-g", str(TEST_GRIPPER), "--rest-on", "-z", "--units", "mm", "--verify", "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    validate(doc)
    assert doc["verification"][0]["held"] is True


@pytest.mark.extra("sim")
def test_cli_verify_bad_input(planned, tmp_path):
    part, plan_json = planned

    def run(*args):
        return runner.invoke(app, ["verify", *[str(a) for a in args]])

    r = run(part, tmp_path / "missing.json")
    assert r.exit_code == 2 and r.stderr.startswith("error: ") and "no such plan file" in r.stderr
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    r = run(part, bad)
    assert r.exit_code == 2 and "not valid JSON" in r.stderr
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"schema": "something/1"}))
    r = run(part, other)
    assert r.exit_code == 2 and "not a gripselect plan" in r.stderr and "'something/1'" in r.stderr
    # a plan without poses (the thesis' filters only)
    nogeo = tmp_path / "nogeo.json"
    r = runner.invoke(app, ["plan", str(part), "-g", str(TEST_GRIPPER), "--rest-on", "-z", "--units", "mm", "--no-geometry", "-o", str(nogeo)])
    assert r.exit_code == 0
    r = run(part, nogeo, "--units", "mm")
    assert r.exit_code == 2 and "no grasp poses to test" in r.stderr
    # the plan of another part
    big = _flat(tmp_path, box(50, 30, 20, name="other"), "other")
    r = run(big, plan_json, "--units", "mm")
    assert r.exit_code == 2 and "made for another part" in r.stderr
    r = run(tmp_path / "nope.flat", plan_json)
    assert r.exit_code == 2 and "no such file" in r.stderr
    with pytest.raises(PlanFileError, match="no such plan file"):
        from gripselect.sim.planfile import read_plan_file

        read_plan_file(tmp_path / "missing.json")


@pytest.mark.extra("sim")
def test_cli_verify_refuses_openings_and_grippers_it_cannot_simulate(planned, tmp_path):
    part, plan_json = planned
    doc = json.loads(plan_json.read_text())

    def run_with(edit, name):
        d = json.loads(json.dumps(doc))
        edit(d)
        f = tmp_path / name
        f.write_text(json.dumps(d))
        return runner.invoke(app, ["verify", str(part), str(f), "--units", "mm"])

    def pose(d):
        return d["selection"]["grip"]["pose"]

    # an opening past the gripper's travel (85 mm), a pre-opening below the opening
    r = run_with(lambda d: pose(d).update(opening_mm=120.0), "wide.json")
    assert r.exit_code == 2 and "the grasp closes to 120 mm, outside test-gripper's opening range 0–85 mm" in r.stderr
    r = run_with(lambda d: pose(d).update(pre_opening_mm=1.0), "pre.json")
    assert r.exit_code == 2 and "pre_opening_mm 1.0 is not between the grasp's opening" in r.stderr
    # a damaged gripper description: a negative pad, a NaN friction
    r = run_with(lambda d: d["devices"]["gripper"].update(pad_width=-20.0), "pad.json")
    assert r.exit_code == 2 and "devices.gripper.pad_width is -20.0; expected a finite size" in r.stderr
    r = run_with(lambda d: d["devices"]["gripper"].update(friction=float("nan")), "mu.json")
    assert r.exit_code == 2 and "devices.gripper.friction is nan" in r.stderr


def test_a_damaged_cache_entry_is_decomposed_again(tmp_path):
    from gripselect.readers.flatfile import parse_flat

    bracket = parse_flat(prism([(0, 0), (50, 0), (50, 8), (8, 8), (8, 40), (0, 40)], 30), units="mm")
    pieces, how = convex_pieces(bracket)
    assert how == "shell"
    (entry,) = (tmp_path / "cache" / "shell").glob("*.npz")
    for damage in (b"", entry.read_bytes()[:100]):  # empty (EOFError), truncated (BadZipFile)
        entry.write_bytes(damage)
        again, how = convex_pieces(bracket)
        assert how == "shell" and all(np.array_equal(a, b) for a, b in zip(pieces, again))
        assert convex_pieces(bracket)[1] == "shell (cache)"  # and the entry was written anew
    assert not list((tmp_path / "cache" / "shell").glob("*.tmp"))


def test_verification_table_renders():
    from rich.console import Console

    from gripselect.report.table import verification_table

    r = VerifyResult(candidate=3, pose=0, held=False, reason="rotated", detail="the part turned 12.0° in the hand",
                     slip_mm=1.5, rotation_deg=12.0, force=50.0, force_needed=61.2)
    console = Console(width=100, record=True)
    console.print(verification_table([r]))
    text = console.export_text()
    assert "rotated" in text and "#3" in text and "61.2" in text and "turned 12.0°" in text
    assert math.isclose(r.to_dict()["rotation_deg"], 12.0)
