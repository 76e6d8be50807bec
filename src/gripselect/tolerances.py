"""The one tolerance object every stage uses.

Never scatter literal tolerances: take a :class:`Tolerances` (or the default one) and
read the field you need.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["Tolerances", "DEFAULT_TOLERANCES", "SCORE_DIGITS", "significant"]


@dataclass(frozen=True)
class Tolerances:
    """Geometric tolerances, in millimetres and degrees.

    linear_mm : points closer than this are the same point; a point this close to a
        plane lies on it; widths and gaps below it are zero.
    angular_deg : two directions within this angle are parallel (faces pair when their
        outward normals are antiparallel within it).
    orientation_deg : a closing axis within this angle of the table normal is
        ``bad_orientation`` (one jaw would have to pass under the part).  Steeper tilts
        are left to the collision checks.
    area_mm2 : faces and overlaps smaller than this are ignored as slivers.
    """

    linear_mm: float = 1e-2
    angular_deg: float = 0.5
    orientation_deg: float = 5.0
    area_mm2: float = 1e-3

    def __post_init__(self) -> None:
        for name in ("linear_mm", "angular_deg", "orientation_deg", "area_mm2"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                from .errors import UsageError

                raise UsageError(f"tolerance {name} must be a positive finite number, got {value!r}")

    @property
    def cos_angular(self) -> float:
        """cos(angular_deg): two unit vectors are parallel when |a·b| ≥ this."""
        return math.cos(math.radians(self.angular_deg))

    @property
    def sin_orientation(self) -> float:
        return math.sin(math.radians(self.orientation_deg))


DEFAULT_TOLERANCES = Tolerances()


#: scores and pose qualities are compared after rounding to this many significant
#: digits, so that two values equal in exact arithmetic tie (and go by id) whatever the
#: float noise (snap-rounded overlays move areas by about 1e-6)
SCORE_DIGITS = 6


def significant(value: float, digits: int = SCORE_DIGITS) -> float:
    """``value`` rounded to ``digits`` significant digits (for ranking ties)."""
    return float(f"{value:.{digits}g}")
