"""The receiver in the simulator: a total-power backend looking through the beam.

Every integration (ICD 3.5: whole EIU sample periods, default 10 ms) gives
the antenna temperature, in kelvin, of what the beam really sees:

* the sky: each compact source of the catalogue (:mod:`.sky`) contributes
  ``G S exp(-tau A) B(d)``, with the gain ``G = efficiency x area / (2 k)``
  (K/Jy), ``S`` its flux density at the receiver's frequency (Jy), ``tau``
  the zenith opacity, ``A = 1/sin(el)`` the airmass and ``B`` the Gaussian
  beam of FWHM ``1.2 lambda / D`` at the source's distance ``d`` from where
  the beam lies on the sky (the physical antenna's geometry, the true
  refraction, and the atmosphere's anomalous refraction, all three);
* the Sun, the Moon and the planets (:mod:`.bodies`) as discs of brightness
  temperature ``T_b`` and their apparent radius: each contributes
  ``eta_mb T_b exp(-tau A) f(d)``, ``f`` the fraction of the beam inside the
  disc, ``eta_mb = G (2 k / Jy) Omega_mb / lambda^2`` the main-beam
  efficiency that makes a small disc give exactly its flux density
  ``2 k T_b Omega_disc / lambda^2`` through ``G`` (``Omega_mb = pi FWHM^2 /
  (4 ln 2)``: 1.28 x the aperture efficiency for a 1.2 lambda/D beam); a disc
  much larger than the beam gives ``eta_mb T_b exp(-tau A)``;
* the system: the receiver (``tsys_k`` at the zenith less the zenith
  atmosphere's emission) plus the atmosphere's emission
  ``T_atm (1 - exp(-tau A))`` at the beam's elevation, ``T_atm`` the
  effective temperature of the emitting layer (0.95 x the ground's, K);
* the gain's 1/f drift (:class:`GainDrift`) multiplying it all;
* radiometer noise: Gaussian, ``T / sqrt(bandwidth x integration time)``.

Units: angles in deg unless the name says arcsec, temperatures K, flux
density Jy, frequencies GHz/MHz as named, times s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .bodies import Body, body_topocentric, disc_fraction, load_bodies
from .sky import Site, Source, load_sources, topocentric

BOLTZMANN = 1.380649e-23
"""J/K (exact, SI 2019)."""
JANSKY = 1e-26
"""W m^-2 Hz^-1."""
LIGHT = 299_792_458.0
"""m/s."""
BEAM_FACTOR = 1.2
"""FWHM of the beam in units of wavelength / diameter (a tapered illumination)."""
FOUR_LN2 = 4.0 * math.log(2.0)
LOWEST_EL_DEG = 2.0
"""The airmass is taken at no less than this elevation (1/sin 2 deg = 28.7)."""
SOURCE_EVERY_S = 1.0
"""The sources' sky positions are recomputed this often (s) and interpolated
linearly between (the sky turns 15 arcsec/s: the curvature over 1 s is
below 1e-4 arcsec)."""
BODY_EVERY_S = 10.0
"""The bodies' positions and radii likewise (s): each costs a DE421 look-up
with light time (~1 ms); the curvature of 10 s of the sky's turning is below
0.01 arcsec, the Moon's own motion (0.5 arcsec/s) is linear over it."""


@dataclass(frozen=True)
class Dish:
    """ANTENNA.md [dish]: diameter (m), aperture efficiency (0..1)."""

    diameter_m: float = 40.0
    aperture_efficiency: float = 0.5

    @property
    def gain_k_per_jy(self) -> float:
        """Antenna gain, K/Jy: efficiency x geometric area / (2 k)."""
        area = math.pi * (self.diameter_m / 2.0) ** 2
        return self.aperture_efficiency * area * JANSKY / (2.0 * BOLTZMANN)


@dataclass(frozen=True)
class ReceiverSpec:
    """ANTENNA.md [receiver]: frequency (GHz), system temperature at the
    zenith (K), bandwidth (MHz), gain drift (fraction rms, 1/f, over 10 s)."""

    frequency_ghz: float = 22.0
    tsys_k: float = 60.0
    bandwidth_mhz: float = 500.0
    gain_drift: float = 1e-4

    def fwhm_arcsec(self, dish: Dish) -> float:
        """The beam's full width at half maximum (arcsec): 1.2 lambda / D."""
        wavelength = LIGHT / (self.frequency_ghz * 1e9)
        return math.degrees(BEAM_FACTOR * wavelength / dish.diameter_m) * 3600.0


@dataclass(frozen=True)
class SkyConditions:
    """ANTENNA.md [sky]: zenith opacity; the anomalous refraction's rms (arcsec
    per axis on the sky, correlated over ``anomalous_time_s``, 10 s)."""

    zenith_opacity: float = 0.05
    anomalous_refraction_arcsec: float = 1.0
    anomalous_time_s: float = 10.0


@dataclass(frozen=True)
class ReceiverSetup:
    """Everything the receiver's model needs from the antenna file."""

    site: Site = field(default_factory=Site)
    dish: Dish = field(default_factory=Dish)
    receiver: ReceiverSpec = field(default_factory=ReceiverSpec)
    sky: SkyConditions = field(default_factory=SkyConditions)
    ground_temperature_c: float = 10.0
    """The [atmosphere]'s temperature: the emitting layer is 0.95 x this (K)."""


class OrnsteinUhlenbeck:
    """A stationary Gauss-Markov process: rms ``sigma``, correlation time ``tau`` (s),
    exp(-dt/tau) correlation between samples dt apart (exact discretisation)."""

    def __init__(self, sigma: float, tau: float, rng: np.random.Generator) -> None:
        self.sigma, self.tau, self.rng = sigma, tau, rng
        self.value = float(rng.normal(0.0, sigma)) if sigma > 0 else 0.0

    def step(self, dt: float) -> float:
        if self.sigma > 0:
            a = math.exp(-dt / self.tau)
            self.value = a * self.value + self.sigma * math.sqrt(1.0 - a * a) * float(
                self.rng.normal()
            )
        return self.value


GAIN_DRIFT_TIMES_S = (0.1, 0.316, 1.0, 3.16, 10.0)
"""Correlation times of the gain drift's components: equal variance per
half-decade from 0.1 to 10 s is a 1/f spectrum over that band."""


class GainDrift:
    """The receiver's gain fluctuation: fraction of the power, 1/f between
    0.016 and 1.6 Hz, total rms ``rms`` (the [receiver]'s gain_drift: its
    rms over a 10 s stretch is about that, the slowest part setting the
    corner); a sum of Ornstein-Uhlenbeck processes of equal variance."""

    def __init__(self, rms: float, rng: np.random.Generator) -> None:
        sigma = rms / math.sqrt(len(GAIN_DRIFT_TIMES_S))
        self.parts = [OrnsteinUhlenbeck(sigma, tau, rng) for tau in GAIN_DRIFT_TIMES_S]

    def step(self, dt: float) -> float:
        return sum(p.step(dt) for p in self.parts)


def _distance(az: float, el: float, s_az: np.ndarray, s_el: np.ndarray) -> np.ndarray:
    """Angular distance (deg) from (az, el) to each of (s_az, s_el), deg."""
    e1, e2 = np.radians(el), np.radians(s_el)
    cos_d = np.sin(e1) * np.sin(e2) + np.cos(e1) * np.cos(e2) * np.cos(np.radians(s_az - az))
    return np.asarray(np.degrees(np.arccos(np.clip(cos_d, -1.0, 1.0))))


class Receiver:
    """The total-power backend's truth; :meth:`integrate` gives one integration."""

    def __init__(
        self,
        setup: ReceiverSetup,
        epoch_unix_s: float,
        seed: int,
        sources: tuple[Source, ...] | None = None,
        bodies: tuple[Body, ...] | None = None,
    ) -> None:
        self.setup = setup
        self.epoch = epoch_unix_s
        self.sources = load_sources() if sources is None else sources
        self.bodies = load_bodies() if bodies is None else bodies
        rx = setup.receiver
        self.fluxes = np.array([s.flux_jy(rx.frequency_ghz) for s in self.sources])
        self.brightness = np.array([b.brightness_k(rx.frequency_ghz) for b in self.bodies])
        self.gain = setup.dish.gain_k_per_jy
        self.fwhm_deg = rx.fwhm_arcsec(setup.dish) / 3600.0
        wavelength = LIGHT / (rx.frequency_ghz * 1e9)
        omega_mb = math.pi * math.radians(self.fwhm_deg) ** 2 / (4.0 * math.log(2.0))
        self.eta_mb = self.gain * 2.0 * BOLTZMANN / JANSKY * omega_mb / wavelength**2
        """Main-beam efficiency: a disc much larger than the beam gives eta_mb x T_b."""
        tau = setup.sky.zenith_opacity
        self.t_atm = 0.95 * (273.15 + setup.ground_temperature_c)
        self.t_rx = rx.tsys_k - self.t_atm * (1.0 - math.exp(-tau))
        if self.t_rx <= 0:
            raise ValueError(
                f"[receiver] tsys_k {rx.tsys_k:g} K is less than the zenith atmosphere's "
                f"emission {self.t_atm * (1 - math.exp(-tau)):.1f} K ([sky] zenith_opacity "
                f"{tau:g}): no receiver temperature is left"
            )
        rng = np.random.default_rng([seed, 0x7B])
        self.rng = rng
        sigma = setup.sky.anomalous_refraction_arcsec / 3600.0
        self.wander_az = OrnsteinUhlenbeck(sigma, setup.sky.anomalous_time_s, rng)
        self.wander_el = OrnsteinUhlenbeck(sigma, setup.sky.anomalous_time_s, rng)
        self.drift = GainDrift(rx.gain_drift, rng)
        self._t_last: float | None = None
        self._cache: tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                           np.ndarray, np.ndarray] | None = None  # fmt: skip
        self._body_cache: tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                np.ndarray, np.ndarray] | None = None  # fmt: skip
        if self.bodies:  # the ephemeris opened now, not in the first integration's time
            self.body_positions(0.0)

    # -- the sky ---------------------------------------------------------------------

    def source_positions(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Topocentric (az, el) deg of every source at simulated time ``t`` (s)."""
        k = math.floor(t / SOURCE_EVERY_S)
        t0 = k * SOURCE_EVERY_S
        if self._cache is None or self._cache[0] != t0:
            old = self._cache
            if old is not None and old[0] + SOURCE_EVERY_S == t0:  # the last one's end
                az0, el0 = old[5], old[6]
            else:
                az0, el0 = topocentric(self.sources, self.epoch + t0, self.setup.site)
            az1, el1 = topocentric(self.sources, self.epoch + t0 + SOURCE_EVERY_S, self.setup.site)
            daz = (az1 - az0 + 180.0) % 360.0 - 180.0
            self._cache = (t0, az0, el0, daz, el1 - el0, az1, el1)
        _, az0, el0, daz, del_, _, _ = self._cache
        f = (t - t0) / SOURCE_EVERY_S
        return az0 + f * daz, el0 + f * del_

    def body_positions(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Topocentric (az, el) and apparent radius, deg, of every body at
        simulated time ``t`` (s), interpolated as the sources' are."""
        t0 = math.floor(t / BODY_EVERY_S) * BODY_EVERY_S
        if self._body_cache is None or self._body_cache[0] != t0:
            old = self._body_cache
            if old is not None and old[0] + BODY_EVERY_S == t0:  # the last one's end
                az0, el0, r0 = (old[1] + old[3]) % 360.0, old[2] + old[4], old[6]
            else:
                az0, el0, r0 = body_topocentric(self.bodies, self.epoch + t0, self.setup.site)
            az1, el1, r1 = body_topocentric(
                self.bodies, self.epoch + t0 + BODY_EVERY_S, self.setup.site
            )
            daz = (az1 - az0 + 180.0) % 360.0 - 180.0
            self._body_cache = (t0, az0, el0, daz, el1 - el0, r0, r1)
        _, az0, el0, daz, del_, radius, _ = self._body_cache
        f = (t - t0) / BODY_EVERY_S
        return az0 + f * daz, el0 + f * del_, radius

    def _dimmed(self, el: np.ndarray) -> np.ndarray:
        airmass = 1.0 / np.sin(np.radians(np.maximum(el, LOWEST_EL_DEG)))
        return np.asarray(np.exp(-self.setup.sky.zenith_opacity * airmass))

    def sky_temperature(self, t: float, az: float, el: float) -> float:
        """Antenna temperature (K) of the sources and the bodies' discs, the
        beam lying at topocentric (az, el) deg, each dimmed by the atmosphere's
        opacity."""
        total = 0.0
        if self.sources:
            s_az, s_el = self.source_positions(t)
            d = _distance(az, el, s_az, s_el)
            near = d < 5.0 * self.fwhm_deg
            if near.any():
                beam = np.exp(-FOUR_LN2 * (d[near] / self.fwhm_deg) ** 2)
                dim = self._dimmed(s_el[near])
                total += float(self.gain * np.sum(self.fluxes[near] * dim * beam))
        if self.bodies:
            b_az, b_el, radius = self.body_positions(t)
            d = _distance(az, el, b_az, b_el)
            for i in np.flatnonzero(d < radius + 5.0 * self.fwhm_deg):
                f = float(disc_fraction(d[i], float(radius[i]), self.fwhm_deg)[0])
                dimmed = float(self._dimmed(b_el[i : i + 1])[0])
                total += self.eta_mb * float(self.brightness[i]) * dimmed * f
        return total

    def system_temperature(self, el: float) -> float:
        """Receiver plus atmospheric emission at elevation ``el`` (deg), K."""
        airmass = 1.0 / math.sin(math.radians(max(el, LOWEST_EL_DEG)))
        tau = self.setup.sky.zenith_opacity
        return self.t_rx + self.t_atm * (1.0 - math.exp(-tau * airmass))

    # -- one integration -------------------------------------------------------------------

    def integrate(self, t: float, seconds: float, az: float, el: float) -> float:
        """The power (K) of the integration of ``seconds`` ending at ``t`` (s of
        simulated time), the beam on topocentric (az, el) deg (geometry and true
        refraction applied; the anomalous refraction is added here)."""
        dt = seconds if self._t_last is None else max(t - self._t_last, 1e-9)
        self._t_last = t
        cos_el = max(math.cos(math.radians(el)), 1e-6)
        wander_az = self.wander_az.step(dt) / cos_el
        wander_el = self.wander_el.step(dt)
        gain = 1.0 + self.drift.step(dt)
        t_mid = t - seconds / 2.0
        ideal = self.sky_temperature(t_mid, az - wander_az, el - wander_el)
        total = (self.system_temperature(el) + ideal) * gain
        noise = total / math.sqrt(self.setup.receiver.bandwidth_mhz * 1e6 * seconds)
        return total + noise * float(self.rng.normal())
