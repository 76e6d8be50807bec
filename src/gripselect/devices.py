"""The world model: grippers, vises and setups, as validated plain data.

Device files are TOML.  Every dimensional number carries its unit as a string
(``"7.5 in"``, ``"20 mm"``, ``"140 N"``, ``"1.2 kg"``, ``"15 deg"``); only dimensionless
numbers (friction coefficients, fractions) are bare.  A missing field, a wrong type, a
negative or out-of-range value is a :class:`DeviceError` that names the file and the field.

Gripper frame (DESIGN.md): origin at the centre between the pads, z = approach direction
(towards the part), y = closing direction, x = across the fingers.  The fingers hang
from the palm along +z; the fingertips are at z = +pad.height/2 + tip_margin… see
:class:`Gripper` for the exact geometry.

Vise frame: origin on the floor (or the parallels' top) at the centre between the jaws,
z up, y = closing direction, x along the jaws.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .errors import DeviceError

__all__ = [
    "Gripper",
    "Vise",
    "Setup",
    "load_device",
    "load_gripper",
    "load_vise",
    "load_setup",
    "builtin_devices",
    "parse_quantity",
    "MATERIALS",
]

# -- quantities ------------------------------------------------------------------------------

_UNITS: dict[str, tuple[str, float]] = {
    # length → mm
    "mm": ("length", 1.0),
    "cm": ("length", 10.0),
    "m": ("length", 1000.0),
    "in": ("length", 25.4),
    "inch": ("length", 25.4),
    "ft": ("length", 304.8),
    "um": ("length", 1e-3),
    # force → N
    "N": ("force", 1.0),
    "kN": ("force", 1000.0),
    "lbf": ("force", 4.4482216152605),
    # mass → kg
    "kg": ("mass", 1.0),
    "g": ("mass", 1e-3),
    "lb": ("mass", 0.45359237),
    # angle → degrees
    "deg": ("angle", 1.0),
    "rad": ("angle", 180.0 / math.pi),
    # speed → mm/s
    "mm/s": ("speed", 1.0),
    "m/s": ("speed", 1000.0),
    # density → kg/m³
    "kg/m3": ("density", 1.0),
    "g/cm3": ("density", 1000.0),
    # acceleration → m/s²
    "m/s2": ("acceleration", 1.0),
    "g0": ("acceleration", 9.80665),
}
_CANONICAL = {"length": "mm", "force": "N", "mass": "kg", "angle": "deg", "speed": "mm/s", "density": "kg/m3", "acceleration": "m/s2"}
_QTY = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([A-Za-z/0-9]+)\s*$")


def parse_quantity(value: Any, dimension: str, where: str) -> float:
    """Parse ``"7.5 in"`` into the canonical unit of ``dimension`` (mm, N, kg, deg, …)."""
    example = {"length": "'20 mm' or '0.75 in'", "force": "'140 N'", "mass": "'1.5 kg'", "angle": "'15 deg'",
               "speed": "'50 mm/s'", "density": "'2700 kg/m3'", "acceleration": "'4.9 m/s2'"}[dimension]
    if isinstance(value, bool) or not isinstance(value, str):
        raise DeviceError(f"{where}: expected a {dimension} with its unit, like {example}, found {value!r}")
    m = _QTY.match(value)
    if not m:
        raise DeviceError(f"{where}: expected a {dimension} with its unit, like {example}, found {value!r}")
    number, unit_name = float(m.group(1)), m.group(2)
    if unit_name not in _UNITS:
        raise DeviceError(f"{where}: unknown unit {unit_name!r} in {value!r}; {dimension} units: "
                          + ", ".join(k for k, (d, _) in _UNITS.items() if d == dimension))
    dim, scale = _UNITS[unit_name]
    if dim != dimension:
        raise DeviceError(f"{where}: expected a {dimension}, found a {dim} ({value!r})")
    result = number * scale
    if not math.isfinite(result):
        raise DeviceError(f"{where}: {value!r} is not a finite number")
    return result


# -- field specs --------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Spec:
    key: str                 # dotted TOML key
    dimension: str | None    # None: bare number
    minimum: float = 0.0
    strict: bool = False     # minimum excluded
    maximum: float = math.inf
    required: bool = True
    default: float | None = None


class _Fields:
    """Reads a TOML table against field specs, collecting the values by attribute name."""

    def __init__(self, data: Mapping[str, Any], source: str):
        self.data = data
        self.source = source

    def where(self, key: str) -> str:
        return f"{self.source}: field {key}"

    def get(self, key: str):
        node: Any = self.data
        for part in key.split("."):
            if not isinstance(node, Mapping) or part not in node:
                return None
            node = node[part]
        return node

    def value(self, spec: _Spec) -> float:
        raw = self.get(spec.key)
        where = self.where(spec.key)
        if raw is None:
            if spec.required:
                raise DeviceError(f"{where} is missing")
            return float(spec.default) if spec.default is not None else math.nan
        if spec.dimension is None:
            if isinstance(raw, bool) or not isinstance(raw, (int, float)):
                raise DeviceError(f"{where}: expected a number, found {raw!r}")
            x = float(raw)
            if not math.isfinite(x):
                raise DeviceError(f"{where}: expected a finite number, found {raw!r}")
        else:
            x = parse_quantity(raw, spec.dimension, where)
        unit = "" if spec.dimension is None else " " + _CANONICAL[spec.dimension]
        if x < spec.minimum or (spec.strict and x <= spec.minimum):
            rel = "greater than" if spec.strict else "at least"
            raise DeviceError(f"{where}: must be {rel} {spec.minimum:g}{unit}, found {raw!r}")
        if x > spec.maximum:
            raise DeviceError(f"{where}: must be at most {spec.maximum:g}{unit}, found {raw!r}")
        return x

    def text(self, key: str, *, required: bool = True, default: str = "") -> str:
        raw = self.get(key)
        if raw is None:
            if required:
                raise DeviceError(f"{self.where(key)} is missing")
            return default
        if not isinstance(raw, str):
            raise DeviceError(f"{self.where(key)}: expected a string, found {raw!r}")
        return raw

    def check_unknown(self, allowed: set[str]) -> None:
        def walk(node, prefix):
            for k, v in node.items():
                key = f"{prefix}{k}"
                if isinstance(v, Mapping):
                    walk(v, key + ".")
                elif key not in allowed:
                    near = ", ".join(sorted(a for a in allowed if a.split(".")[0] == key.split(".")[0])) or ", ".join(sorted(allowed))
                    raise DeviceError(f"{self.source}: unknown field {key} (known here: {near})")

        walk(self.data, "")


_GRIPPER_FIELDS = {
    "min_opening": _Spec("opening.min", "length"),
    "max_opening": _Spec("opening.max", "length", strict=True),
    "pad_width": _Spec("pad.width", "length", strict=True),
    "pad_height": _Spec("pad.height", "length", strict=True),
    "pad_thickness": _Spec("pad.thickness", "length"),
    "friction": _Spec("pad.friction", None, strict=True, maximum=5.0),
    "min_contact": _Spec("pad.min_contact", None, strict=True, maximum=1.0, required=False, default=0.25),
    "finger_length": _Spec("finger.length", "length", strict=True),
    "finger_thickness": _Spec("finger.thickness", "length", strict=True),
    "finger_width": _Spec("finger.width", "length", strict=True),
    "tip_margin": _Spec("finger.tip_margin", "length"),
    "palm_width": _Spec("palm.width", "length", strict=True),
    "palm_depth": _Spec("palm.depth", "length", strict=True),
    "palm_height": _Spec("palm.height", "length", strict=True),
    "approach": _Spec("motion.approach", "length", strict=True),
    "retreat": _Spec("motion.retreat", "length", strict=True),
    "grip_force": _Spec("force.grip", "force", strict=True),
    "min_grip_force": _Spec("force.min", "force", required=False, default=0.0),
    "payload": _Spec("force.payload", "mass", strict=True),
    "mass": _Spec("mass", "mass", required=False, default=0.0),
}

_VISE_FIELDS = {
    "min_opening": _Spec("opening.min", "length"),
    "max_opening": _Spec("opening.max", "length", strict=True),
    "jaw_width": _Spec("jaw.width", "length", strict=True),
    "jaw_height": _Spec("jaw.height", "length", strict=True),
    "jaw_thickness": _Spec("jaw.thickness", "length", strict=True),
    "friction": _Spec("jaw.friction", None, strict=True, maximum=5.0),
    "floor_height": _Spec("floor.height", "length"),
    "floor_width": _Spec("floor.width", "length", strict=True),
    "min_clamp_depth": _Spec("clamp.min_depth", "length", strict=True),
    "clamp_force": _Spec("clamp.force", "force", strict=True),
    "body_length": _Spec("body.length", "length", strict=True),
}


class _ShortRepr:
    """Short reprs for devices and setups, as trimesh's: what it is, not every field
    (``summary()`` and the fields hold the rest)."""

    def __repr__(self) -> str:
        if isinstance(self, Setup):
            devs = [f"{d.kind} {d.name!r}" for d in (self.gripper, self.vise) if d is not None]
            bits = devs + [f"rest_on {self.rest_on!r}"] + ([f"expose {', '.join(self.expose)}"] if self.expose else [])
            return f"<gripselect.Setup: {', '.join(bits)}>"
        force = (f"grip force {self.grip_force:.4g} N" if isinstance(self, Gripper)
                 else f"clamp force {self.clamp_force:.4g} N")
        return (f"<gripselect.{type(self).__name__} {self.name!r}: opens {self.min_opening:.4g}–{self.max_opening:.4g} mm, "
                f"{force}>")


@dataclass(frozen=True, repr=False)
class Gripper(_ShortRepr):
    """A parallel-jaw gripper.  Lengths mm, forces N, masses kg.

    Geometry in the gripper frame (origin between the pad centres, z = approach, y =
    closing, x = across):

    - each pad is a box pad_width (x) × pad_thickness (y) × pad_height (z), its contact
      face at y = ±opening/2, centred on z = 0;
    - each finger is a box finger_width (x) × finger_thickness (y) × finger_length (z)
      behind its pad (|y| from opening/2 + pad_thickness outward), reaching from the
      fingertip at z = pad_height/2 + tip_margin back to the palm;
    - the palm is a box palm_depth (x) × palm_width (y) × palm_height (z) behind the
      fingers' roots.

    grip_force is the normal force each pad exerts at full command (N); payload is the
    datasheet's rated part mass (kg); friction is the pad–part friction coefficient;
    min_contact is the least fraction of the pad that a contact patch must span across
    its narrow side (optional, default 0.25: a pad overhanging a low part or a small
    part passes, a pad over a thin edge or a corner does not; the mechanics judge the
    real patch).
    """

    name: str
    description: str
    source: str
    min_opening: float
    max_opening: float
    pad_width: float
    pad_height: float
    pad_thickness: float
    friction: float
    min_contact: float
    finger_length: float
    finger_thickness: float
    finger_width: float
    tip_margin: float
    palm_width: float
    palm_depth: float
    palm_height: float
    approach: float
    retreat: float
    grip_force: float
    min_grip_force: float
    payload: float
    mass: float
    path: str = ""

    kind = "gripper"

    @property
    def pad_area(self) -> float:
        return self.pad_width * self.pad_height

    @property
    def tip_z(self) -> float:
        """z of the fingertips in the gripper frame (beyond the pad centres, mm)."""
        return self.pad_height / 2 + self.tip_margin

    @property
    def root_z(self) -> float:
        """z where the fingers meet the palm (negative: behind the pads, mm)."""
        return self.tip_z - self.finger_length

    def summary(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "path"} | {"kind": "gripper"}


@dataclass(frozen=True, repr=False)
class Vise(_ShortRepr):
    """A machine vise.  Lengths mm, forces N.

    Vise frame: origin at the top of the floor (or parallels) midway between the jaws,
    z up, y = closing direction, x along the jaws.  Each jaw is a box jaw_width (x) ×
    jaw_thickness (y) × jaw_height (z) standing on the vise bed at z = -floor_height,
    so the part, resting on the floor, is gripped over the band
    0 ≤ z ≤ jaw_height - floor_height; the clamp depth must be at least
    min_clamp_depth.  The floor (or parallels) is floor_width wide (along y, centred)
    and body_length long (along x).
    """

    name: str
    description: str
    source: str
    min_opening: float
    max_opening: float
    jaw_width: float
    jaw_height: float
    jaw_thickness: float
    friction: float
    floor_height: float
    floor_width: float
    min_clamp_depth: float
    clamp_force: float
    body_length: float
    path: str = ""

    kind = "vise"

    @property
    def grip_band(self) -> float:
        """Height of the jaws above the floor (mm): the most a jaw can cover."""
        return self.jaw_height - self.floor_height

    def summary(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "path"} | {"kind": "vise"}


def _read_toml(path: Path) -> dict:
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise DeviceError(f"{path}: cannot read the device file ({exc.strerror or exc})") from None
    try:
        return tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError:
        raise DeviceError(f"{path}: not a text file") from None
    except tomllib.TOMLDecodeError as exc:
        raise DeviceError(f"{path}: not valid TOML ({exc})") from None


def _build(cls, specs: dict[str, _Spec], data: Mapping[str, Any], source: str, path: str):
    f = _Fields(data, source)
    allowed = {s.key for s in specs.values()} | {"kind", "name", "description", "source"}
    f.check_unknown(allowed)
    values = {attr: f.value(spec) for attr, spec in specs.items()}
    name = f.text("name")
    if not re.match(r"^[A-Za-z0-9][A-Za-z0-9_.+-]*$", name):
        raise DeviceError(f"{source}: field name: {name!r} is not a device name (letters, digits, - _ . +)")
    obj = cls(name=name, description=f.text("description", required=False), source=f.text("source", required=False),
              path=path, **values)
    _check_relations(obj, source)
    return obj


def _check_relations(dev, source: str) -> None:
    def bad(msg):
        raise DeviceError(f"{source}: {msg}")

    if dev.min_opening > dev.max_opening:
        bad(f"field opening.min ({dev.min_opening:g} mm) is larger than opening.max ({dev.max_opening:g} mm)")
    if isinstance(dev, Gripper):
        if dev.finger_length < dev.pad_height + dev.tip_margin:
            bad(f"field finger.length ({dev.finger_length:g} mm) is shorter than pad.height + finger.tip_margin "
                f"({dev.pad_height + dev.tip_margin:g} mm): the pad would stick out of the finger")
        if dev.palm_width < dev.max_opening + 2 * (dev.pad_thickness + dev.finger_thickness):
            bad(f"field palm.width ({dev.palm_width:g} mm) is narrower than the fingers at full opening "
                f"({dev.max_opening + 2 * (dev.pad_thickness + dev.finger_thickness):g} mm)")
        if dev.min_grip_force > dev.grip_force:
            bad(f"field force.min ({dev.min_grip_force:g} N) is larger than force.grip ({dev.grip_force:g} N)")
    if isinstance(dev, Vise):
        if dev.floor_height >= dev.jaw_height:
            bad(f"field floor.height ({dev.floor_height:g} mm) is not below the top of the jaws (jaw.height {dev.jaw_height:g} mm)")
        if dev.min_clamp_depth > dev.grip_band:
            bad(f"field clamp.min_depth ({dev.min_clamp_depth:g} mm) is more than the jaws stand above the floor "
                f"({dev.grip_band:g} mm)")


def _builtin_dir():
    return resources.files("gripselect") / "data" / "devices"


def builtin_devices() -> dict[str, Path]:
    """Built-in device files by name."""
    out = {}
    for entry in sorted(_builtin_dir().iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".toml"):
            out[entry.name[: -len(".toml")]] = Path(str(entry))
    return out


def load_device(spec: str | Path, *, base: Path | None = None) -> Gripper | Vise:
    """Load a device by built-in name or file path (relative to ``base`` if given).

    Returns
    -------
    Gripper or Vise, as the file's ``kind`` says; validated, in mm.

    Raises
    ------
    DeviceError
        for an unknown name (with the nearest built-in: "did you mean …"), a file that
        is missing or not TOML, or a field that is missing, unknown or out of range
        (the message names the file and the field).
    """
    spec_s = str(spec)
    builtins = builtin_devices()
    if not spec_s.strip():
        raise DeviceError(f"expected a built-in device name ({', '.join(builtins)}) or a device file, found an empty name")
    if spec_s in builtins:
        path = builtins[spec_s]
    else:
        path = Path(spec_s)
        if base is not None and not path.is_absolute():
            path = base / path
        if not path.exists():
            from .suggest import did_you_mean

            raise DeviceError(
                f"no device {spec_s!r}{did_you_mean(spec_s, builtins)}: not a built-in ({', '.join(builtins)}) and no such file"
            )
    data = _read_toml(path)
    kind = data.get("kind")
    source = str(path) if spec_s not in builtins else f"{spec_s} (built-in)"
    if kind == "gripper":
        return _build(Gripper, _GRIPPER_FIELDS, data, source, str(path))
    if kind == "vise":
        return _build(Vise, _VISE_FIELDS, data, source, str(path))
    raise DeviceError(f"{source}: field kind: expected 'gripper' or 'vise', found {kind!r}")


def load_gripper(spec: str | Path, *, base: Path | None = None) -> Gripper:
    """Load a gripper by built-in name (``gripselect devices``) or device file.

    Returns
    -------
    Gripper

    Raises
    ------
    DeviceError
        as :func:`load_device`, or when the device is a vise.
    """
    dev = load_device(spec, base=base)
    if not isinstance(dev, Gripper):
        raise DeviceError(f"device {spec} is a {dev.kind}, not a gripper")
    return dev


def load_vise(spec: str | Path, *, base: Path | None = None) -> Vise:
    """Load a vise by built-in name (``gripselect devices``) or device file.

    Returns
    -------
    Vise

    Raises
    ------
    DeviceError
        as :func:`load_device`, or when the device is a gripper.
    """
    dev = load_device(spec, base=base)
    if not isinstance(dev, Vise):
        raise DeviceError(f"device {spec} is a {dev.kind}, not a vise")
    return dev


# -- materials ------------------------------------------------------------------------------------

#: density in kg/m³
MATERIALS = {
    "aluminium": 2700.0,
    "aluminum": 2700.0,
    "steel": 7850.0,
    "stainless": 8000.0,
    "cast-iron": 7200.0,
    "brass": 8500.0,
    "copper": 8960.0,
    "titanium": 4430.0,
    "abs": 1050.0,
    "pla": 1240.0,
    "nylon": 1150.0,
    "pom": 1410.0,
    "wood": 700.0,
}


# -- setups ----------------------------------------------------------------------------------------


@dataclass(frozen=True, repr=False)
class Setup(_ShortRepr):
    """The cell around one planning job: devices, the part's pose, the task.

    rest_on : how the part lies on the table: a face or entity name (that face down),
        a direction in the part frame pointing down onto the table (``-z``,
        ``0,0,-1``), ``auto`` (the most probable stable pose) or ``all``; None = not
        given (no orientation filter runs, and the plan says so).
    expose : entity names (faces fN, surfaces SN, edges eN, …) the vise must leave free.
    yaw_deg : rotation of the part about the table normal (deg).
    position_mm : (x, y) of the part's reference point on the table (mm).
    material / density : density in kg/m³ (material name wins if both unset → aluminium).
    """

    gripper: Gripper | None
    vise: Vise | None
    rest_on: str | None = None
    expose: tuple[str, ...] = ()
    yaw_deg: float = 0.0
    position_mm: tuple[float, float] = (0.0, 0.0)
    material: str = "aluminium"
    density: float = MATERIALS["aluminium"]
    acceleration: float = 0.5 * 9.80665
    path: str = ""


_SETUP_KEYS = {"gripper", "vise", "part.rest_on", "part.expose", "part.yaw", "part.position", "part.material",
               "part.density", "task.acceleration", "task.expose"}


def _setup_device(f: _Fields, key: str, loader, p: Path):
    """The setup's gripper or vise (None when not given); its errors say which setup file named it."""
    if f.get(key) is None:
        return None
    spec = f.text(key)
    try:
        return loader(spec, base=p.parent)
    except DeviceError as exc:
        raise DeviceError(f"{f.where(key)}: {exc}") from None


def load_setup(path: str | Path) -> Setup:
    """Load a setup (cell) file: gripper, vise, the part's pose and the exposed entities.

    Returns
    -------
    Setup
        its devices loaded (relative device paths are taken from the setup's folder).

    Raises
    ------
    DeviceError
        for a missing file, a bad field, or a device that cannot be loaded.
    """
    p = Path(path)
    if not p.exists():
        raise DeviceError(f"{path}: no such setup file")
    data = _read_toml(p)
    src = str(p)
    f = _Fields(data, src)
    f.check_unknown(_SETUP_KEYS)
    gripper = _setup_device(f, "gripper", load_gripper, p)
    vise = _setup_device(f, "vise", load_vise, p)
    if gripper is None and vise is None:
        raise DeviceError(f"{src}: a setup needs a gripper, a vise or both (fields gripper, vise)")
    rest = f.get("part.rest_on")
    if rest is not None:
        if isinstance(rest, list):
            if len(rest) != 3 or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in rest):
                raise DeviceError(f"{src}: field part.rest_on: expected a face name, a direction like '-z' or [0, 0, -1], 'auto' or 'all', found {rest!r}")
            rest = ",".join(repr(float(x)) for x in rest)
        elif not isinstance(rest, str):
            raise DeviceError(f"{src}: field part.rest_on: expected a face name, a direction like '-z' or [0, 0, -1], 'auto' or 'all', found {rest!r}")
    expose_raw = f.get("part.expose")
    if expose_raw is None:
        expose_raw = f.get("task.expose")
    expose: tuple[str, ...] = ()
    if expose_raw is not None:
        if not isinstance(expose_raw, list) or not all(isinstance(x, str) for x in expose_raw):
            raise DeviceError(f"{src}: field part.expose: expected a list of entity names like ['S2', 'e5'], found {expose_raw!r}")
        expose = tuple(expose_raw)
    yaw = f.value(_Spec("part.yaw", "angle", minimum=-360.0, maximum=360.0, required=False, default=0.0))
    pos_raw = f.get("part.position")
    position = (0.0, 0.0)
    if pos_raw is not None:
        if not isinstance(pos_raw, list) or len(pos_raw) != 2:
            raise DeviceError(f"{src}: field part.position: expected two lengths like ['100 mm', '50 mm'], found {pos_raw!r}")
        position = tuple(parse_quantity(x, "length", f"{src}: field part.position") for x in pos_raw)  # type: ignore[assignment]
    material = f.text("part.material", required=False, default="aluminium")
    if material not in MATERIALS:
        raise DeviceError(f"{src}: field part.material: unknown material {material!r}; known: {', '.join(sorted(MATERIALS))}")
    density = MATERIALS[material]
    if f.get("part.density") is not None:
        density = f.value(_Spec("part.density", "density", strict=True, maximum=30000.0))
    accel = f.value(_Spec("task.acceleration", "acceleration", maximum=1000.0, required=False, default=0.5 * 9.80665))
    return Setup(gripper=gripper, vise=vise, rest_on=rest, expose=expose, yaw_deg=yaw, position_mm=position,
                 material=material, density=density, acceleration=accel, path=src)
