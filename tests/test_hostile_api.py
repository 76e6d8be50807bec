"""Issue 20: wrong types in the Python API, bad plan files for verify, outputs that would
overwrite inputs, setup conflicts, and the exit code of a bug."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from typer.testing import CliRunner

from flatgen import box
from gripselect import plan
from gripselect.batch import Settings, run_batch
from gripselect.cli import INTERNAL_ERROR_EXIT, app
from gripselect.devices import load_setup, load_vise
from gripselect.errors import GripselectError, UsageError
from gripselect.poses import GraspOptions

EXAMPLES = Path(__file__).resolve().parents[1] / "src" / "gripselect" / "examples"
CUBE = EXAMPLES / "cube.flat"
runner = CliRunner()


@pytest.mark.parametrize("kwargs,match", [
    (dict(gripper=load_vise("cdws-vise")), r"gripper: expected a gripper.*found a Vise \('cdws-vise'\)"),
    (dict(gripper="cdws-gripper", rest_on=3), r"rest_on: expected a face name"),
    (dict(gripper="cdws-gripper", setup={}), r"setup: expected a setup"),
    (dict(gripper="cdws-gripper", tolerances=None), r"tolerances: expected a Tolerances"),
    (dict(gripper="cdws-gripper", units=25.4), r"units: expected a length unit name"),
    (dict(gripper="cdws-gripper", units=""), r"units: expected a length unit name"),
    (dict(gripper="cdws-gripper", density="heavy"), r"density: expected a number in kg/m³"),
    (dict(gripper="cdws-gripper", density=-1.0), r"density: expected a finite number"),
    (dict(gripper="cdws-gripper", solid=True), r"solid: expected a solid number"),
    (dict(gripper="cdws-gripper", geometry="yes"), r"geometry: expected True or False"),
    (dict(gripper="cdws-gripper", grasp_options={}), r"grasp_options: expected a GraspOptions"),
    (dict(gripper="cdws-gripper", expose=[2]), r"expose: expected an entity name"),
    (dict(gripper="cdws-gripper", material=7850), r"material: expected a material name"),
])
def test_wrong_types_in_plan_are_usage_errors_naming_the_argument(kwargs, match):
    with pytest.raises(UsageError, match=match):
        plan(CUBE, **kwargs)


def test_a_gripper_named_as_the_vise_is_a_device_error():
    from gripselect.errors import DeviceError

    with pytest.raises(DeviceError, match="device cdws-gripper is a gripper, not a vise"):
        plan(CUBE, vise="cdws-gripper")


def test_one_string_is_one_entity_not_its_characters():
    p = plan(CUBE, gripper="cdws-gripper", vise="cdws-vise", rest_on="f4", expose="S2", scoring="seed")
    assert p.setup.expose == ("S2",)
    assert Settings(gripper="cdws-gripper", expose="S2").expose == ("S2",)


@pytest.mark.parametrize("value", [math.inf, -1.0, math.nan, "2"])
def test_grasp_options_refuse_non_finite_or_negative_clearance(value):
    with pytest.raises(UsageError, match="table_clearance"):
        GraspOptions(table_clearance=value)


def test_table_clearance_inf_on_the_command_line_is_exit_2():
    r = runner.invoke(app, ["plan", str(CUBE), "-g", "cdws-gripper", "--rest-on", "f4", "--table-clearance", "inf"])
    assert r.exit_code == 2 and "table_clearance" in r.output and "Traceback" not in r.output


def test_batch_api_type_errors_and_a_single_path(tmp_path):
    with pytest.raises(UsageError, match="settings: expected a gripselect.batch.Settings"):
        run_batch([CUBE], tmp_path / "o.jsonl", None)
    with pytest.raises(UsageError, match="Settings.density"):
        run_batch([CUBE], tmp_path / "o.jsonl", Settings(gripper="cdws-gripper", density="x"))
    # one path given as a string is one input, not its characters
    s = run_batch(str(CUBE), tmp_path / "one.jsonl", Settings(gripper="cdws-gripper", rest_on="f4"), jobs=1,
                  progress=False)
    assert s.parts == 1 and s.planned == 1


def test_batch_output_never_overwrites_an_input_or_a_foreign_file(tmp_path):
    part = tmp_path / "c.flat"
    part.write_text(CUBE.read_text())
    before = part.read_bytes()
    r = runner.invoke(app, ["batch", str(part), "-o", str(part), "-g", "cdws-gripper", "--no-progress"])
    assert r.exit_code == 2 and "is one of the parts to plan" in r.output
    assert part.read_bytes() == before
    notes = tmp_path / "notes.txt"
    notes.write_text("my notes\n")
    r = runner.invoke(app, ["batch", str(part), "-o", str(notes), "-g", "cdws-gripper", "--no-progress"])
    assert r.exit_code == 2 and "is not a batch's JSONL records" in r.output
    assert notes.read_text() == "my notes\n"
    # its own records are resumed
    out = tmp_path / "out.jsonl"
    for _ in range(2):
        r = runner.invoke(app, ["batch", str(part), "-o", str(out), "-g", "cdws-gripper", "--no-progress"])
        assert r.exit_code == 0, r.output
    assert len(out.read_text().splitlines()) == 1


def test_setup_with_both_expose_fields_is_an_error(tmp_path):
    f = tmp_path / "cell.toml"
    f.write_text('gripper = "cdws-gripper"\n[part]\nexpose = ["S2"]\n[task]\nexpose = ["f3"]\n')
    with pytest.raises(GripselectError, match="both part.expose and task.expose"):
        load_setup(f)


def _plan_file(tmp_path) -> tuple[Path, Path, dict]:
    part = tmp_path / "block.flat"
    part.write_text(box(40, 30, 20, name="block"))
    out = tmp_path / "plan.json"
    r = runner.invoke(app, ["plan", str(part), "-g", "cdws-gripper", "--rest-on", "-z", "--units", "mm", "-o", str(out)])
    assert r.exit_code == 0, r.output
    return part, out, json.loads(out.read_text())


def test_verify_refuses_damaged_plan_files(tmp_path):
    part, out, doc = _plan_file(tmp_path)
    bad = tmp_path / "bad.json"
    cases = [
        (lambda d: d.__setitem__("setup", "x"), "setup must be a JSON object"),
        (lambda d: d.__setitem__("candidates", {"a": 1}), "candidates must be a JSON array"),
        (lambda d: d["selection"].__setitem__("grip", [1]), "selection.grip must be a JSON object"),
        (lambda d: d["setup"].__setitem__("density_kg_m3", -1), "setup.density_kg_m3 must be a density"),
        (lambda d: d["setup"].__setitem__("density_kg_m3", "heavy"), "setup.density_kg_m3 must be a density"),
        (lambda d: d["devices"]["gripper"].__setitem__("pad_width", "wide"), "devices.gripper.pad_width must be a number"),
    ]
    for change, message in cases:
        d = json.loads(out.read_text())
        change(d)
        bad.write_text(json.dumps(d))
        r = runner.invoke(app, ["verify", str(part), str(bad), "--units", "mm"])
        assert r.exit_code == 2, (message, r.output)
        assert message in r.output and "Traceback" not in r.output
    bad.write_text("[" * 100000 + "]" * 100000)
    r = runner.invoke(app, ["verify", str(part), str(bad), "--units", "mm"])
    assert r.exit_code == 2 and "nested too deeply" in r.output


def test_a_bug_is_exit_3_not_1(monkeypatch):
    import gripselect.planner as planner

    def broken(*a, **k):
        raise ValueError("a bug")

    monkeypatch.setattr(planner, "plan", broken)
    r = runner.invoke(app, ["plan", str(CUBE), "-g", "cdws-gripper"])
    assert r.exit_code == INTERNAL_ERROR_EXIT == 3
    assert "internal error: ValueError: a bug (please report" in r.output


@pytest.mark.parametrize("name,raw,shown", [
    ("markup", "[/bold] bad [red]red[/red]", "[/bold] bad [red]red[/red]"),
    ("esc", "evil \x1b]0;pwned\x07 \x1b[2J clear", "evil \\x1b]0;pwned\\x07 \\x1b[2J clear"),
])
def test_part_names_are_data_in_the_terminal(tmp_path, name, raw, shown):
    f = tmp_path / f"{name}.flat"
    f.write_text(CUBE.read_text().replace("' Cuboid '", f"'{raw}'"))
    for args in (["plan", str(f), "-g", "cdws-gripper", "-V", "cdws-vise", "--rest-on", "f4"], ["inspect", str(f)]):
        r = runner.invoke(app, args)
        assert r.exit_code in (0, 1), r.output
        assert shown in r.output  # the name as written: markup not applied, escapes visible
        assert "\x1b]" not in r.output and "\x07" not in r.output and "\x1b[2J" not in r.output
