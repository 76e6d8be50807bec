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
import os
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
    "Tcp",
    "Joints",
    "gripper2parent",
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
    # pressure → MPa (N/mm²)
    "MPa": ("pressure", 1.0),
    "N/mm2": ("pressure", 1.0),
    "kPa": ("pressure", 1e-3),
    "bar": ("pressure", 0.1),
    "psi": ("pressure", 0.00689475729),
}
_CANONICAL = {"length": "mm", "force": "N", "mass": "kg", "angle": "deg", "speed": "mm/s", "density": "kg/m3", "acceleration": "m/s2", "pressure": "MPa"}
_QTY = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([A-Za-z/0-9]+)\s*$")


def parse_quantity(value: Any, dimension: str, where: str) -> float:
    """Parse ``"7.5 in"`` into the canonical unit of ``dimension`` (mm, N, kg, deg, …)."""
    example = {"length": "'20 mm' or '0.75 in'", "force": "'140 N'", "mass": "'1.5 kg'", "angle": "'15 deg'",
               "speed": "'50 mm/s'", "density": "'2700 kg/m3'", "acceleration": "'4.9 m/s2'", "pressure": "'5 MPa'"}[dimension]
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


#: defaults of the contact limits (docs/poses.md): a contact patch narrower than this
#: across its narrow side is a sliver (mm); the pad's allowed mean contact pressure (MPa =
#: N/mm²), assumed for elastomer or polymer fingertip pads on machined metal
DEFAULT_MIN_CONTACT_WIDTH = 2.0
DEFAULT_MAX_PRESSURE = 5.0

_GRIPPER_FIELDS = {
    "min_opening": _Spec("opening.min", "length"),
    "max_opening": _Spec("opening.max", "length", strict=True),
    "pad_width": _Spec("pad.width", "length", strict=True),
    "pad_height": _Spec("pad.height", "length", strict=True),
    "pad_thickness": _Spec("pad.thickness", "length"),
    "friction": _Spec("pad.friction", None, strict=True, maximum=5.0),
    "min_contact_width": _Spec("pad.min_contact_width", "length", strict=True, required=False,
                               default=DEFAULT_MIN_CONTACT_WIDTH),
    "max_pressure": _Spec("pad.max_pressure", "pressure", strict=True, required=False, default=DEFAULT_MAX_PRESSURE),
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
    min_contact_width is the least width (mm) of a contact patch across its narrow side
    (optional, default 2 mm: a sliver is refused); max_pressure is the mean contact
    pressure the pad may put on the part (MPa = N/mm², optional, default 5): the force
    commanded on a patch is at most max_pressure × its area, and a patch that cannot
    carry min_grip_force that way is refused.  Whether the grasp then holds is the
    mechanics' call (docs/poses.md).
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
    min_contact_width: float
    max_pressure: float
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
    tcp: "Tcp | None" = None
    joints: "Joints | None" = None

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
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name not in _NOT_SUMMARY} | {"kind": "gripper"}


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
    tcp: "Tcp | None" = None

    kind = "vise"

    @property
    def grip_band(self) -> float:
        """Height of the jaws above the floor (mm): the most a jaw can cover."""
        return self.jaw_height - self.floor_height

    def summary(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name not in _NOT_SUMMARY} | {"kind": "vise"}


# -- tool frames and joints ([tcp], [joints]) ----------------------------------------------------

#: Gripper and Vise fields left out of summary(): not plain numbers (the plan JSON keeps its shape)
_NOT_SUMMARY = {"path", "tcp", "joints"}

_ROS_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$")
_TCP_KEYS = {"tcp.parent", "tcp.xyz", "tcp.rpy"}
_JOINT_KEYS = {"joints.model", "joints.names", "joints.scale", "joints.offset", "joints.radius", "joints.phase",
               "joints.lower", "joints.upper"}
_FRAME_KEYS = {"gripper": _TCP_KEYS | _JOINT_KEYS, "vise": _TCP_KEYS}
JOINT_MODELS = ("prismatic", "linkage")


def _rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF's fixed-axis roll-pitch-yaw (rad): R = Rz(yaw) · Ry(pitch) · Rx(roll), (3, 3)."""
    cr, sr, cp, sp, cy, sy = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw), math.sin(yaw)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    return rz @ ry @ rx


@dataclass(frozen=True)
class Tcp:
    """Where gripselect's device frame sits on the device's parent link (``[tcp]``).

    For a gripper the parent is the link the hand is mounted by (the end effector's
    parent link in MoveIt: the flange, or the hand's base link) and the device frame is
    gripselect's gripper frame (origin between the pads, z = approach, y = closing) with
    the joints at zero; for a vise the parent is its base link and the device frame is
    the vise frame.

    parent : the parent link's name (a ROS name: letters, digits, _ and /).
    xyz : (3,) the device frame's origin in the parent link, mm.
    rpy : (3,) its orientation as URDF's ``<origin rpy>``: fixed-axis roll, pitch, yaw
        in rad, R = Rz(yaw) · Ry(pitch) · Rx(roll).
    """

    parent: str
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def device2parent(self) -> np.ndarray:
        """(4, 4) the device frame in the parent link (translation in mm)."""
        m = np.eye(4)
        m[:3, :3] = _rpy_matrix(*self.rpy)
        m[:3, 3] = self.xyz
        return m


@dataclass(frozen=True)
class Joints:
    """The gripper's joints and the map from the opening to their positions (``[joints]``).

    model ``prismatic``: one prismatic joint per finger (or one with a mimic); joint i's
    position in metres is ``scale[i] · opening + offset[i]`` (opening in metres, offset
    in mm in the file and here).

    model ``linkage``: one revolute joint q (rad) drives both fingers on parallel
    linkages (a parallelogram: the pads stay parallel).  Each pad face is at
    ``opening/2 = offset + radius · cos(q + phase)`` from the centre plane, and the
    pads move along the approach by ``radius · (sin(q + phase) − sin(lower + phase))``
    from where they are at ``q = lower`` (where ``[tcp]`` is given).  offset, radius mm;
    phase rad; q + phase must stay within [0, π] so that the map is one-to-one.

    lower, upper : the joint limits (m for prismatic, rad for linkage); a position
    outside is clamped to them (a closed 2F-85 rests at its 0.8 rad limit).
    """

    names: tuple[str, ...]
    model: str
    scale: tuple[float, ...] = ()
    offset: tuple[float, ...] = ()
    radius: float = 0.0
    phase: float = 0.0
    lower: float = -math.inf
    upper: float = math.inf

    @property
    def joint_type(self) -> str:
        """``prismatic`` (positions in m) or ``revolute`` (positions in rad)."""
        return "prismatic" if self.model == "prismatic" else "revolute"

    def _angle(self, opening_mm: float) -> float:
        c = (opening_mm / 2.0 - self.offset[0]) / self.radius
        q = math.acos(min(1.0, max(-1.0, c))) - self.phase
        return min(self.upper, max(self.lower, q))

    def positions(self, opening_mm: float) -> tuple[float, ...]:
        """The joint positions (m or rad, in ``names`` order) for an opening between the
        pads of ``opening_mm`` mm, clamped to [lower, upper]."""
        if self.model == "prismatic":
            return tuple(min(self.upper, max(self.lower, k * opening_mm / 1000.0 + o / 1000.0))
                         for k, o in zip(self.scale, self.offset))
        return (self._angle(opening_mm),)

    def rise(self, opening_mm: float) -> float:
        """How far (mm, along the gripper frame's +z) the pads' centre lies beyond where
        ``[tcp]`` puts it, at this opening: 0 for prismatic fingers."""
        if self.model == "prismatic":
            return 0.0
        q0 = self.lower if math.isfinite(self.lower) else 0.0
        return self.radius * (math.sin(self._angle(opening_mm) + self.phase) - math.sin(q0 + self.phase))


def gripper2parent(gripper: "Gripper", opening_mm: float) -> np.ndarray | None:
    """(4, 4) gripselect's gripper frame in the gripper's parent link (``[tcp]``, mm) with
    the pads ``opening_mm`` apart (a linkage moves them along the approach); None when
    the device file has no ``[tcp]``."""
    if gripper.tcp is None:
        return None
    m = gripper.tcp.device2parent.copy()
    if gripper.joints is not None:
        m[:3, 3] += m[:3, 2] * gripper.joints.rise(opening_mm)
    return m


def _ros_name(f: _Fields, key: str) -> str:
    name = f.text(key)
    if not _ROS_NAME.match(name):
        raise DeviceError(f"{f.where(key)}: {name!r} is not a ROS link or joint name (letters, digits, _ and /, "
                          "not starting with a digit)")
    return name


def _triple(f: _Fields, key: str, dimension: str, example: str) -> tuple[float, float, float]:
    raw = f.get(key)
    if raw is None:
        return (0.0, 0.0, 0.0)
    if not isinstance(raw, list) or len(raw) != 3:
        raise DeviceError(f"{f.where(key)}: expected three {dimension}s like {example}, found {raw!r}")
    return tuple(parse_quantity(x, dimension, f"{f.where(key)}[{i}]") for i, x in enumerate(raw))  # type: ignore[return-value]


def _read_tcp(f: _Fields) -> Tcp | None:
    if f.get("tcp") is None:
        return None
    if not isinstance(f.get("tcp"), Mapping):
        raise DeviceError(f"{f.where('tcp')}: expected a table [tcp] with parent, xyz and rpy")
    parent = _ros_name(f, "tcp.parent")
    xyz = _triple(f, "tcp.xyz", "length", "['0 mm', '0 mm', '130 mm']")
    rpy_deg = _triple(f, "tcp.rpy", "angle", "['0 deg', '0 deg', '-45 deg']")
    return Tcp(parent=parent, xyz=xyz, rpy=tuple(math.radians(a) for a in rpy_deg))  # type: ignore[arg-type]


def _read_joints(f: _Fields) -> Joints | None:
    if f.get("joints") is None:
        return None
    if not isinstance(f.get("joints"), Mapping):
        raise DeviceError(f"{f.where('joints')}: expected a table [joints] with model and names")
    model = f.text("joints.model")
    if model not in JOINT_MODELS:
        raise DeviceError(f"{f.where('joints.model')}: expected one of {', '.join(JOINT_MODELS)}, found {model!r}")
    names_raw = f.get("joints.names")
    if not isinstance(names_raw, list) or not names_raw or not all(isinstance(n, str) for n in names_raw):
        raise DeviceError(f"{f.where('joints.names')}: expected a list of joint names like ['finger_joint'], found {names_raw!r}")
    for i, n in enumerate(names_raw):
        if not _ROS_NAME.match(n):
            raise DeviceError(f"{f.where('joints.names')}[{i}]: {n!r} is not a ROS joint name (letters, digits, _ and /)")
    if len(set(names_raw)) != len(names_raw):
        raise DeviceError(f"{f.where('joints.names')}: a joint is named twice in {names_raw!r}")
    names = tuple(names_raw)
    if model == "prismatic":
        for key in ("joints.radius", "joints.phase"):
            if f.get(key) is not None:
                raise DeviceError(f"{f.where(key)}: only for model 'linkage' (this is 'prismatic': scale and offset)")
        scale_raw = f.get("joints.scale")
        if (not isinstance(scale_raw, list) or len(scale_raw) != len(names)
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in scale_raw)):
            raise DeviceError(f"{f.where('joints.scale')}: expected {len(names)} number(s), one per joint (metres of joint "
                              f"travel per metre of opening, like 0.5), found {scale_raw!r}")
        scale = tuple(float(x) for x in scale_raw)
        for i, k in enumerate(scale):
            if not math.isfinite(k) or k == 0.0 or abs(k) > 10.0:
                raise DeviceError(f"{f.where('joints.scale')}[{i}]: must be a non-zero number within ±10, found {scale_raw[i]!r}")
        off_raw = f.get("joints.offset")
        if off_raw is None:
            offset = (0.0,) * len(names)
        else:
            if not isinstance(off_raw, list) or len(off_raw) != len(names):
                raise DeviceError(f"{f.where('joints.offset')}: expected {len(names)} length(s), one per joint, like "
                                  f"['0 mm'], found {off_raw!r}")
            offset = tuple(parse_quantity(x, "length", f"{f.where('joints.offset')}[{i}]") for i, x in enumerate(off_raw))
        dim, to_si = "length", 1e-3
        extra: dict = {"scale": scale, "offset": offset}
    else:
        if len(names) != 1:
            raise DeviceError(f"{f.where('joints.names')}: model 'linkage' drives both fingers from one joint (the others "
                              f"mimic it in the robot description), found {len(names)} names")
        if f.get("joints.scale") is not None:
            raise DeviceError(f"{f.where('joints.scale')}: only for model 'prismatic' (this is 'linkage': offset, radius, phase)")
        off = f.value(_Spec("joints.offset", "length", minimum=-math.inf))
        radius = f.value(_Spec("joints.radius", "length", strict=True))
        phase = math.radians(f.value(_Spec("joints.phase", "angle", minimum=-360.0, maximum=360.0)))
        dim, to_si = "angle", math.pi / 180.0
        extra = {"offset": (off,), "radius": radius, "phase": phase}
    lims = []
    for key, default in (("joints.lower", -math.inf), ("joints.upper", math.inf)):
        v = f.get(key)
        lims.append(default if v is None else parse_quantity(v, dim, f.where(key)) * to_si)
    if lims[0] >= lims[1]:
        raise DeviceError(f"{f.where('joints.lower')}: must be below joints.upper, found {f.get('joints.lower')!r} and "
                          f"{f.get('joints.upper')!r}")
    if model == "linkage":
        if not (math.isfinite(lims[0]) and math.isfinite(lims[1])):
            raise DeviceError(f"{f.where('joints.lower')}: model 'linkage' needs both joint limits (lower and upper, like "
                              "'0 rad' and '0.8 rad')")
        if lims[0] + extra["phase"] < -1e-9 or lims[1] + extra["phase"] > math.pi + 1e-9:
            raise DeviceError(f"{f.where('joints.phase')}: joints.lower + phase and joints.upper + phase must lie within "
                              f"0 to 180 deg (one opening per angle), found {math.degrees(lims[0] + extra['phase']):.4g} to "
                              f"{math.degrees(lims[1] + extra['phase']):.4g} deg")
    return Joints(names=names, model=model, lower=lims[0], upper=lims[1], **extra)


def _frame_tables(f: _Fields, kind: str) -> dict:
    """The optional [tcp] (grippers and vises) and [joints] (grippers) of a device file."""
    out: dict = {}
    tcp = _read_tcp(f)
    if tcp is not None:
        out["tcp"] = tcp
    if kind == "gripper":
        joints = _read_joints(f)
        if joints is not None:
            out["joints"] = joints
    return out


def _check_joints(g: "Gripper", source: str) -> None:
    """A linkage must reach the whole opening range (else the map would be made up), and
    prismatic joints must stay within their limits over it (else the scale is wrong)."""
    j = g.joints
    if j is None:
        return
    if j.model == "prismatic":
        for key, w in (("opening.min", g.min_opening), ("opening.max", g.max_opening)):
            for name, k, o in zip(j.names, j.scale, j.offset):
                x = k * w / 1000.0 + o / 1000.0
                if x < j.lower - 1e-9 or x > j.upper + 1e-9:
                    raise DeviceError(f"{source}: field joints.scale: joint {name} would be at {x * 1000:g} mm at {key} = "
                                      f"{w:g} mm, outside its limits ({j.lower * 1000:g} to {j.upper * 1000:g} mm)")
        return
    off, r = j.offset[0], j.radius
    for key, w in (("opening.min", g.min_opening), ("opening.max", g.max_opening)):
        c = (w / 2 - off) / r
        if not -1.0 - 1e-9 <= c <= 1.0 + 1e-9:
            raise DeviceError(f"{source}: field joints.radius: the linkage (offset {off:g} mm, radius {r:g} mm) cannot open "
                              f"the pads to {key} = {w:g} mm (half of it must lie within offset ± radius)")


#: the largest device or setup file read (bytes)
DEVICE_FILE_MAX_BYTES = 4 << 20


def _read_toml(path: Path) -> dict:
    from .gate import read_bounded

    data = read_bounded(path, DEVICE_FILE_MAX_BYTES, "device or setup file (TOML)", DeviceError)
    try:
        return tomllib.loads(data.decode("utf-8"))
    except RecursionError:
        raise DeviceError(f"{path}: the TOML is nested too deeply; not a device or setup file") from None
    except UnicodeDecodeError:
        raise DeviceError(f"{path}: not a text file") from None
    except tomllib.TOMLDecodeError as exc:
        raise DeviceError(f"{path}: not valid TOML ({exc})") from None


def _build(cls, specs: dict[str, _Spec], data: Mapping[str, Any], source: str, path: str):
    f = _Fields(data, source)
    if cls is Gripper and f.get("pad.min_contact") is not None:
        raise DeviceError(f"{f.where('pad.min_contact')}: this field (a fraction of the pad) is no longer used: "
                          "contacts are judged by width and pressure; give pad.min_contact_width (e.g. \"2 mm\") "
                          "and pad.max_pressure (e.g. \"5 MPa\") instead (docs/devices.md)")
    allowed = {s.key for s in specs.values()} | {"kind", "name", "description", "source"}
    allowed |= _FRAME_KEYS[cls.kind]
    f.check_unknown(allowed)
    values = {attr: f.value(spec) for attr, spec in specs.items()}
    values |= _frame_tables(f, cls.kind)
    name = f.text("name")
    if not re.match(r"^[A-Za-z0-9][A-Za-z0-9_.+-]*$", name):
        raise DeviceError(f"{source}: field name: {name!r} is not a device name (letters, digits, - _ . +)")
    obj = cls(name=name, description=f.text("description", required=False), source=f.text("source", required=False),
              path=path, **values)
    _check_relations(obj, source)
    if getattr(obj, "joints", None) is not None:
        _check_joints(obj, source)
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
    builtins = builtin_devices()
    if not isinstance(spec, (str, os.PathLike)):
        from .arguments import _kind

        raise DeviceError(f"expected a built-in device name ({', '.join(builtins)}) or the path of a device file, found "
                          f"{_kind(spec)}")
    spec_s = os.fspath(spec) if not isinstance(spec, str) else spec
    if not isinstance(spec_s, str) or "\0" in spec_s:
        raise DeviceError(f"expected a built-in device name or the path of a device file, found {spec!r}")
    if not spec_s.strip():
        raise DeviceError(f"expected a built-in device name ({', '.join(builtins)}) or a device file, found an empty name")
    if spec_s in builtins:
        path = builtins[spec_s]
        # a built-in is read once per process (while its file is unchanged): the plans of a
        # catalog, and the vises a no_handover plan tries in its suggestions, ask for the
        # same ones again and again, and a device is immutable
        st = os.stat(path)
        stamp = (st.st_mtime_ns, st.st_size)
        hit = _BUILTIN_LOADED.get(spec_s)
        if hit is not None and hit[0] == stamp:
            return hit[1]
    else:
        path = Path(spec_s)
        if base is not None and not path.is_absolute():
            path = base / path
        if not os.path.lexists(path):  # (a link loop or a dangling link is named by the gate)
            from .suggest import did_you_mean

            raise DeviceError(
                f"no device {spec_s!r}{did_you_mean(spec_s, builtins)}: not a built-in ({', '.join(builtins)}) and no such file"
            )
    data = _read_toml(path)
    kind = data.get("kind")
    source = str(path) if spec_s not in builtins else f"{spec_s} (built-in)"
    if kind == "gripper":
        dev = _build(Gripper, _GRIPPER_FIELDS, data, source, str(path))
    elif kind == "vise":
        dev = _build(Vise, _VISE_FIELDS, data, source, str(path))
    else:
        raise DeviceError(f"{source}: field kind: expected 'gripper' or 'vise', found {kind!r}")
    if spec_s in builtins:
        _BUILTIN_LOADED[spec_s] = (stamp, dev)
    return dev


#: built-in devices loaded in this process: name → ((mtime_ns, size) of the file, device)
_BUILTIN_LOADED: dict[str, tuple[tuple[int, int], "Gripper | Vise"]] = {}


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
    handover_clearance: float | None = None


_SETUP_KEYS = {"gripper", "vise", "part.rest_on", "part.expose", "part.yaw", "part.position", "part.material",
               "part.density", "task.acceleration", "task.expose", "task.handover_clearance"}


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
    if not isinstance(path, (str, os.PathLike)) or "\0" in os.fspath(path):
        from .arguments import _kind

        raise DeviceError(f"expected the path of a setup file, found {_kind(path)}")
    p = Path(path)
    if not os.path.lexists(p):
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
    if expose_raw is not None and f.get("task.expose") is not None:
        raise DeviceError(f"{src}: both part.expose and task.expose are given; give the exposed entities once "
                          "(task.expose)")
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
    clearance = f.value(_Spec("task.handover_clearance", "length", maximum=1000.0, required=False, default=None))
    return Setup(gripper=gripper, vise=vise, rest_on=rest, expose=expose, yaw_deg=yaw, position_mm=position,
                 material=material, density=density, acceleration=accel, path=src,
                 handover_clearance=None if math.isnan(clearance) else clearance)
