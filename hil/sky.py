"""The sky: the antenna's true pointing errors, hidden from the driver.

A pointing model and refraction of the simulator's own (the same shapes as
SPEC section 4, written here again on purpose: the simulator shares no code
with what it tests): to look at an ideal position I the axes must stand at
encoder-frame position I + delta_true(I). A simulated pointing session asks
for the offsets that centre a source, given where the loaded corrections put
the axes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Sky:
    """``model``: P1..P9 in arcsec (P6 = 0); refraction R0 (arcsec), B1, B2 (deg)."""

    model: tuple[float, ...] = (0.0,) * 9
    r0: float = 0.0
    b1: float = 0.0
    b2: float = 0.0

    def delta(self, az: float, el: float) -> tuple[float, float]:
        """True (dAz, dEl) in arcsec at the ideal position (deg)."""
        p1, p2, p3, p4, p5, _, p7, p8, p9 = self.model
        a, e = math.radians(az), math.radians(min(el, 89.9))
        sec = 1.0 / math.cos(e)
        tan = math.tan(e)
        daz = p1 + p2 * sec + p3 * tan - p4 * math.cos(a) * tan + p5 * math.sin(a) * tan
        delv = p7 + p4 * math.sin(a) + p5 * math.cos(a) + p8 * math.sin(e) + p9 * math.cos(e)
        if self.r0:
            arg = 90.0 - el - self.b1 / (el + self.b2)
            delv += self.r0 * abs(math.tan(math.radians(arg)))
        return daz, delv

    def encoder_for(self, az: float, el: float) -> tuple[float, float]:
        """Encoder-frame position (deg) at which the antenna looks at ideal (az, el)."""
        daz, delv = self.delta(az, el)
        return az + daz / 3600.0, el + delv / 3600.0

    def looking_at(self, enc_az: float, enc_el: float) -> tuple[float, float]:
        """The ideal position (deg) the antenna looks at from this encoder position."""
        az, el = enc_az, enc_el
        for _ in range(50):
            daz, delv = self.delta(az, el)
            new = (enc_az - daz / 3600.0, enc_el - delv / 3600.0)
            if abs(new[0] - az) < 1e-12 and abs(new[1] - el) < 1e-12:
                return new
            az, el = new
        return az, el

    def error_arcsec(self, enc_az: float, enc_el: float, az: float, el: float) -> float:
        """Sky distance (arcsec) between where the antenna looks and ideal (az, el)."""
        look_az, look_el = self.looking_at(enc_az, enc_el)
        d_az = (look_az - az) * math.cos(math.radians(el))
        return 3600.0 * math.hypot(d_az, look_el - el)

    def offsets_needed(
        self, az: float, el: float, enc_az: float, enc_el: float
    ) -> tuple[float, float]:
        """(az, el) offsets in arcsec on the axes that centre ideal (az, el) from
        the encoder position the loaded corrections gave."""
        true_az, true_el = self.encoder_for(az, el)
        return (true_az - enc_az) * 3600.0, (true_el - enc_el) * 3600.0


REALISTIC_SKY = Sky(
    model=(95.0, -48.0, 22.0, 14.0, -31.0, 0.0, 120.0, -18.0, 64.0), r0=63.0, b1=4.5, b2=2.5
)
"""A hidden model of a few arcmin (P1 95", P7 120", flexure 64") and the
refraction of a mild day: what the bench calibrates away."""
