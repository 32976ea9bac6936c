"""One antenna axis: inertia, rate/acceleration/jerk limits, limits, brakes.

Angles are the axis angle in the encoder frame (deg); the drive follows a
desired velocity within its rate, acceleration and jerk limits. Soft
prelimits stop motion further out (the flag is raised); passing a final
limit is a drive fault (brakes on). Azimuth runs -90..450 deg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class AxisLimits:
    """Rates in deg/s, deg/s^2, deg/s^3; limit positions in deg (encoder frame)."""

    max_rate: float
    max_accel: float = 0.5
    max_jerk: float = 5.0
    prelimit_min: float = -89.5
    prelimit_max: float = 449.5
    final_min: float = -90.5
    final_max: float = 450.5
    stow: float = 45.0


AZ_LIMITS = AxisLimits(max_rate=1.0, stow=45.0)
EL_LIMITS = AxisLimits(
    max_rate=0.5, prelimit_min=-0.5, prelimit_max=90.5, final_min=-1.5, final_max=91.5, stow=89.57
)


@dataclass
class AxisDynamics:
    """State: position (deg), velocity (deg/s), acceleration (deg/s^2), brakes."""

    limits: AxisLimits
    position: float
    velocity: float = 0.0
    accel: float = 0.0
    brakes: bool = True
    at_final_limit: bool = False

    @property
    def prelimit_pos(self) -> bool:
        return self.position >= self.limits.prelimit_max

    @property
    def prelimit_neg(self) -> bool:
        return self.position <= self.limits.prelimit_min

    def step(self, dt: float, v_desired: float | None) -> None:
        """Advance ``dt`` s towards ``v_desired`` deg/s (None: brake to a stop)."""
        lim = self.limits
        if self.at_final_limit:
            self.velocity = self.accel = 0.0
            self.brakes = True
            return
        if v_desired is None:
            v_desired = 0.0
            if abs(self.velocity) < 1e-4:
                self.velocity = self.accel = 0.0
                self.brakes = True
                return
        self.brakes = False
        v_desired = max(-lim.max_rate, min(lim.max_rate, v_desired))
        # the drive brakes so as to stop at a prelimit, never beyond it
        room_pos = max(lim.prelimit_max - self.position, 0.0)
        room_neg = max(self.position - lim.prelimit_min, 0.0)
        v_desired = min(v_desired, math.sqrt(2.0 * 0.6 * lim.max_accel * room_pos))
        v_desired = max(v_desired, -math.sqrt(2.0 * 0.6 * lim.max_accel * room_neg))
        # acceleration wanted to reach v_desired in one step, limited; jerk limits its change
        a_want = (v_desired - self.velocity) / dt
        # brake early enough that the jerk limit does not overshoot
        a_want = max(-lim.max_accel, min(lim.max_accel, a_want))
        da = max(-lim.max_jerk * dt, min(lim.max_jerk * dt, a_want - self.accel))
        if abs(a_want) < abs(self.accel) and (a_want * self.accel >= 0):
            self.accel = a_want  # releasing acceleration is not jerk-limited downwards
        else:
            self.accel += da
        v_new = self.velocity + self.accel * dt
        if (v_desired - self.velocity) * (v_desired - v_new) < 0:  # do not pass the target
            v_new = v_desired
            self.accel = 0.0
        self.position += 0.5 * (self.velocity + v_new) * dt
        self.velocity = v_new
        if self.position > lim.final_max or self.position < lim.final_min:
            self.at_final_limit = True
            self.velocity = self.accel = 0.0
            self.brakes = True


def approach_velocity(error_deg: float, limits: AxisLimits, gain: float = 4.0) -> float:
    """Velocity (deg/s) that closes a position error without overshoot: the
    smaller of the loop gain times the error and the braking curve sqrt(2 a d)."""
    d = abs(error_deg)
    v = min(gain * d, math.sqrt(2.0 * 0.6 * limits.max_accel * d), limits.max_rate)
    return math.copysign(v, error_deg)
