"""Device and setup files: every field validated, bad ones named."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from gripselect.devices import builtin_devices, load_device, load_gripper, load_setup, load_vise, parse_quantity
from gripselect.errors import DeviceError


def builtin_text(name: str) -> str:
    return builtin_devices()[name].read_text()


def write(tmp_path: Path, text: str, name: str = "dev.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_builtins_load_and_convert_units():
    g = load_gripper("cdws-gripper")
    assert g.max_opening == pytest.approx(7.5 * 25.4)
    assert g.pad_width == pytest.approx(1.5 * 25.4) and g.pad_height == pytest.approx(1.5 * 25.4)
    assert g.finger_length == pytest.approx(6 * 25.4)
    v = load_vise("cdws-vise")
    assert v.max_opening == pytest.approx(5.5 * 25.4)
    assert (v.jaw_height, v.jaw_width) == (pytest.approx(0.375 * 25.4), pytest.approx(6 * 25.4))
    for name in builtin_devices():
        load_device(name)  # every built-in is valid


@pytest.mark.parametrize("text,unit,value", [("7.5 in", "length", 190.5), ("20 mm", "length", 20.0), ("0.2 m", "length", 200.0),
                                             ("140 N", "force", 140.0), ("1.5 kN", "force", 1500.0), ("500 g", "mass", 0.5),
                                             ("90 deg", "angle", 90.0), ("2700 kg/m3", "density", 2700.0), ("1e2 mm", "length", 100.0)])
def test_quantities(text, unit, value):
    assert parse_quantity(text, unit, "x") == pytest.approx(value)


@pytest.mark.parametrize("raw,match", [(7.5, r"expected a length with its unit, like '20 mm' or '0.75 in', found 7.5"),
                                       ("7.5 furlong", r"unknown unit 'furlong'"),
                                       ("7.5 N", r"expected a length, found a force"),
                                       ("seven in", r"expected a length with its unit"),
                                       (True, r"expected a length with its unit")])
def test_bad_quantities(raw, match):
    with pytest.raises(DeviceError, match=match):
        parse_quantity(raw, "length", "field x")


def test_missing_field_named(tmp_path):
    text = builtin_text("cdws-gripper").replace('thickness = "0.5 in"      # assumed\n', "")
    with pytest.raises(DeviceError, match=r"dev\.toml: field finger\.thickness is missing"):
        load_device(write(tmp_path, text))


def test_negative_field_named(tmp_path):
    text = builtin_text("cdws-gripper").replace('max = "7.5 in"', 'max = "-7.5 in"')
    with pytest.raises(DeviceError, match=r"dev\.toml: field opening\.max: must be greater than 0 mm, found '-7\.5 in'"):
        load_device(write(tmp_path, text))


def test_nan_and_type_errors(tmp_path):
    text = builtin_text("cdws-vise").replace("friction = 0.3", "friction = nan")
    with pytest.raises(DeviceError, match=r"field jaw\.friction: expected a finite number, found nan"):
        load_device(write(tmp_path, text))
    text = builtin_text("cdws-vise").replace("friction = 0.3", 'friction = "high"')
    with pytest.raises(DeviceError, match=r"field jaw\.friction: expected a number, found 'high'"):
        load_device(write(tmp_path, text))


def test_unknown_field_and_kind(tmp_path):
    text = builtin_text("cdws-vise") + '\n[jaw2]\nwidth = "1 in"\n'
    with pytest.raises(DeviceError, match=r"unknown field jaw2\.width"):
        load_device(write(tmp_path, text))
    text = builtin_text("cdws-vise").replace('kind = "vise"', 'kind = "robot"')
    with pytest.raises(DeviceError, match=r"field kind: expected 'gripper' or 'vise', found 'robot'"):
        load_device(write(tmp_path, text))


def test_relations_checked(tmp_path):
    text = builtin_text("cdws-gripper").replace('min = "0 in"', 'min = "8 in"')
    with pytest.raises(DeviceError, match=r"field opening\.min \(203\.2 mm\) is larger than opening\.max \(190\.5 mm\)"):
        load_device(write(tmp_path, text))


def test_not_toml(tmp_path):
    with pytest.raises(DeviceError, match=r"dev\.toml: not valid TOML"):
        load_device(write(tmp_path, "kind = gripper = 3"))
    with pytest.raises(DeviceError, match=r"no device 'nowhere\.toml': not a built-in"):
        load_device("nowhere.toml")


def test_setup_file(tmp_path):
    p = write(tmp_path, 'gripper = "cdws-gripper"\nvise = "cdws-vise"\n[part]\nrest_on = "f4"\nexpose = ["S2"]\nmaterial = "steel"\n', "cell.toml")
    s = load_setup(p)
    assert s.gripper.name == "cdws-gripper" and s.vise.name == "cdws-vise"
    assert s.rest_on == "f4" and s.expose == ("S2",) and s.density == 7850.0
    p = write(tmp_path, 'gripper = "cdws-gripper"\n[part]\nrest_on = [0, 0, -1]\n', "cell2.toml")
    assert load_setup(p).rest_on == "0.0,0.0,-1.0"
    p = write(tmp_path, 'gripper = "cdws-gripper"\n[part]\nexpose = "S2"\n', "cell3.toml")
    with pytest.raises(DeviceError, match=r"field part\.expose: expected a list of entity names"):
        load_setup(p)
    p = write(tmp_path, '[part]\nrest_on = "f4"\n', "cell4.toml")
    with pytest.raises(DeviceError, match=r"a setup needs a gripper, a vise or both"):
        load_setup(p)


def test_setup_device_path_relative_to_setup(tmp_path):
    (tmp_path / "my-gripper.toml").write_text(builtin_text("cdws-gripper").replace('name = "cdws-gripper"', 'name = "mine"'))
    p = write(tmp_path, 'gripper = "my-gripper.toml"\n', "cell.toml")
    assert load_setup(p).gripper.name == "mine"


def test_setup_device_errors_name_the_setup_file(tmp_path):
    # found by fuzzing: the device error did not say which setup file named the device
    p = write(tmp_path, 'gripper = "0"\nvise = "cdws-vise"\n', "cell.toml")
    with pytest.raises(DeviceError, match=r"cell\.toml: field gripper: no device '0': not a built-in"):
        load_setup(p)
    p = write(tmp_path, 'gripper = "cdws-gripper"\nvise = "cdws-gripper"\n', "cell2.toml")
    with pytest.raises(DeviceError, match=r"cell2\.toml: field vise: device cdws-gripper is a gripper, not a vise"):
        load_setup(p)
    # an empty name opened the setup's folder ("Is a directory")
    p = write(tmp_path, 'gripper = ""\n', "cell3.toml")
    with pytest.raises(DeviceError, match=r"cell3\.toml: field gripper: expected a built-in device name \(.*\) or a device file, "
                                          r"found an empty name"):
        load_setup(p)


def test_a_builtin_is_read_once_while_its_file_is_unchanged(tmp_path):
    import shutil

    from gripselect import devices

    a = devices.load_device("robotiq-2f85")
    assert devices.load_device("robotiq-2f85") is a  # kept: devices are immutable
    # a file that changed (here: its kept stamp no longer matches) is read again
    stamp, dev = devices._BUILTIN_LOADED["robotiq-2f85"]
    devices._BUILTIN_LOADED["robotiq-2f85"] = ((stamp[0] - 1, stamp[1]), dev)
    b = devices.load_device("robotiq-2f85")
    assert b is not a and b == a
    # a device file by path is read every time
    copy = tmp_path / "mine.toml"
    shutil.copy(devices.builtin_devices()["robotiq-2f85"], copy)
    assert devices.load_device(copy) is not devices.load_device(copy)
