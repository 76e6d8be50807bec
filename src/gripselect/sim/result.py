"""What a simulated grasp test found, and how it was run (plain data, no MuJoCo)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

__all__ = ["SimSettings", "VerifyResult", "REASONS", "DEFAULT_SETTINGS"]

#: every ``reason`` code a test can end with, and what it means
REASONS = {
    "held": "the part stayed in the hand: both fingers touch it, and it moved less than the limits",
    "no_contact": "after closing, a finger does not touch the part (closed on nothing, or blocked)",
    "table_collision": "a finger or the palm ran into the table during the approach or the close",
    "knocked": "the fingers pushed the part over on the table before they closed on it",
    "dropped": "the part fell out of the hand",
    "slipped": "the part slid in the hand further than the slip limit",
    "rotated": "the part turned in the hand further than the rotation limit",
    "unstable": "the simulation diverged (a numerical failure, not a verdict on the grasp)",
}


@dataclass(frozen=True)
class SimSettings:
    """The simulated test: MuJoCo options and the motion.  SI units unless the name
    says otherwise (``_mm``, ``_deg``).

    The defaults are the settings measured to make friction grasps behave physically
    here (``/work/shared/notes/mujoco-shake.md``): elliptic cones, impratio 10,
    noslip iterations (5: the verdicts of the physics tests are those of 10, at two
    thirds of the cost), implicitfast at a 2 ms step, stiff contacts (solref 4 ms,
    solimp 0.95 0.99 1 mm), condim 3 (no torsional friction parameter: the patch's
    multi-point contact gives the torsion).  Each pad is a ``pad_grid`` × ``pad_grid``
    grid of boxes: multi-point CCD (``multiccd``, MuJoCo's default) reports the corners
    of each box's overlap with the part, so a single box pad would resist torsion as if
    pressed at its four corners (1.8 × the torsion of an evenly pressed patch); a 2 × 2
    grid is 11 % above it, and a pad that overhangs the part still touches exactly on
    the strip that remains.

    Motion: settle, approach ``approach_mm`` (at most the gripper's approach) along
    the gripper's z in ``approach_s``, close force-limited at ``close_speed`` per
    finger, hold ``squeeze_s``, lift ``lift_mm`` in ``lift_s``, shake
    ±``shake_mm`` at ``shake_hz`` along each of ``shake_axes`` (world) for
    ``shake_s`` each, then rotate ±``rotate_deg`` at ``rotate_hz`` about each of
    ``rotate_axes`` (gripper frame: ``y`` = the closing axis, ``x`` across the
    fingers) for ``rotate_s`` each.  Shake and rotation start and end smoothly
    (``ramp_s``).

    Verdict: held when both fingers touch the part at the end and the part's pose in
    the hand stayed within ``slip_limit_mm`` and ``rotation_limit_deg`` of its pose
    just after closing, at every sample (every ``sample_every`` steps).
    """

    timestep: float = 0.002
    integrator: str = "implicitfast"
    cone: str = "elliptic"
    impratio: float = 10.0
    noslip_iterations: int = 5
    iterations: int = 50
    ls_iterations: int = 20
    solref: tuple[float, float] = (0.004, 1.0)
    solimp: tuple[float, float, float] = (0.95, 0.99, 0.001)
    settle_s: float = 0.04
    approach_mm: float = 40.0
    approach_s: float = 0.12
    close_speed: float = 0.1
    squeeze_s: float = 0.1
    lift_mm: float = 100.0
    lift_s: float = 0.4
    shake_mm: float = 15.0
    shake_hz: float = 3.0
    shake_s: float = 0.5
    shake_axes: tuple[str, ...] = ("x", "y", "z")
    rotate_deg: float = 15.0
    rotate_hz: float = 2.0
    rotate_s: float = 0.5
    rotate_axes: tuple[str, ...] = ("y",)
    ramp_s: float = 0.1
    slip_limit_mm: float = 10.0
    rotation_limit_deg: float = 10.0
    knock_limit_mm: float = 5.0
    sample_every: int = 5
    hand_mass: float = 1.0
    table_friction: float = 0.5
    pad_grid: int = 2
    explicit_damping: bool = True
    multiccd: bool = True

    @property
    def shake_accel(self) -> float:
        """Peak acceleration of the shake (m/s²): A (2π f)²."""
        return self.shake_mm * 1e-3 * (2 * math.pi * self.shake_hz) ** 2

    def to_dict(self) -> dict:
        out = {}
        for k in self.__dataclass_fields__:
            v = getattr(self, k)
            out[k] = list(v) if isinstance(v, tuple) else v
        return out


DEFAULT_SETTINGS = SimSettings()


def _r(x, digits: int = 4):
    if x is None:
        return None
    x = float(x)
    if not math.isfinite(x):
        return None
    return round(x, digits) + 0.0


@dataclass(frozen=True)
class VerifyResult:
    """One simulated grasp test.

    candidate, pose : which grasp (candidate id, index in its poses); None when the
        grasp was given directly.
    held : the verdict.  reason : a code from :data:`REASONS`; detail : in words.
    slip_mm / rotation_deg : the largest displacement (mm, of the centre of mass) and
        turn (deg) of the part in the hand, after closing, over the whole test
        (None when the fingers never closed on the part).
    final_slip_mm / final_rotation_deg : the same at the end of the test.
    phase : the phase in which the test failed (None when it held).
    force : per-pad normal force commanded (N).  friction : μ.  mass : kg.
    force_needed : the analytic per-pad force that just holds gravity plus the
        shake's peak acceleration (``mechanics.holding``), when the patches are known.
    contact : (finger 1, finger 2) touching the part at the end.
    sim_time : simulated seconds; steps : MuJoCo steps; wall_time / cpu_time : the
        seconds it took, by the clock and of this process's CPU (the two differ when
        other work shares the CPUs); neither is in :meth:`to_dict`, which stays
        identical from run to run.
    pieces : convex pieces of the part's collision model.
    """

    candidate: int | None
    pose: int | None
    held: bool
    reason: str
    detail: str
    slip_mm: float | None
    rotation_deg: float | None
    final_slip_mm: float | None = None
    final_rotation_deg: float | None = None
    phase: str | None = None
    force: float = math.nan
    friction: float = math.nan
    mass: float = math.nan
    force_needed: float | None = None
    contact: tuple[bool, bool] = (False, False)
    knocked_mm: float | None = None
    sim_time: float = 0.0
    steps: int = 0
    pieces: int = 0
    wall_time: float = field(default=0.0, compare=False)
    cpu_time: float = field(default=0.0, compare=False)

    def to_dict(self) -> dict:
        return {
            "candidate": self.candidate,
            "pose": self.pose,
            "held": bool(self.held),
            "reason": self.reason,
            "detail": self.detail,
            "slip_mm": _r(self.slip_mm),
            "rotation_deg": _r(self.rotation_deg),
            "final_slip_mm": _r(self.final_slip_mm),
            "final_rotation_deg": _r(self.final_rotation_deg),
            "phase": self.phase,
            "force_N": _r(self.force),
            "friction": _r(self.friction),
            "mass_kg": _r(self.mass, 6),
            "force_needed_N": _r(self.force_needed),
            "contact": [bool(c) for c in self.contact],
            "knocked_mm": _r(self.knocked_mm),
            "sim_time_s": _r(self.sim_time),
            "steps": int(self.steps),
            "collision_pieces": int(self.pieces),
        }
