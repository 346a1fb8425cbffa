"""Wind the planner does not know, as frozen fields along the flight path: the Dryden
turbulence of MIL-F-8785C at low altitude (along-track and vertical components, and for a
flight in three dimensions the lateral one, reproducible from a seed) and the standard
"1 - cosine" discrete gust.

The Dryden spectra over the spatial frequency Omega (rad/m), each integrating to its
intensity squared over [0, inf):
  Phi_u(Omega) = sigma_u^2 (2 L_u / pi) / (1 + (L_u Omega)^2)
  Phi_w(Omega) = sigma_w^2 (L_w / pi) (1 + 3 (L_w Omega)^2) / (1 + (L_w Omega)^2)^2
  Phi_v(Omega) = sigma_v^2 (L_v / pi) (1 + 3 (L_v Omega)^2) / (1 + (L_v Omega)^2)^2
with, below 1000 ft, h in ft: L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2,
sigma_w = 0.1 W20, sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4, W20 the wind at 20 ft.
A field is synthesised on a uniform grid as a sum of cosines at the grid's frequencies,
each of the spectrum's power in its band and a random phase."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

FT = 0.3048  # m
KNOT = 1852.0 / 3600.0  # m/s
W20_KNOTS = {"light": 15.0, "moderate": 30.0, "severe": 45.0}  # wind at 20 ft by intensity
MIN_ALTITUDE_FT = 10.0  # the low-altitude model's floor
MAX_ALTITUDE_FT = 1000.0  # and its ceiling


@dataclass(frozen=True)
class DrydenLowAltitude:
    """The low-altitude Dryden model at one altitude: scale lengths (m) and intensities (m/s)."""

    L_u: float
    L_w: float
    sigma_u: float
    sigma_w: float

    @classmethod
    def at(cls, intensity: str, altitude_m: float) -> "DrydenLowAltitude":
        if intensity not in W20_KNOTS:
            raise ValueError(f"intensity = {intensity!r}: allowed values are {', '.join(W20_KNOTS)}")
        h = altitude_m / FT
        if not MIN_ALTITUDE_FT <= h <= MAX_ALTITUDE_FT:
            raise ValueError(f"altitude_m = {altitude_m:g}: the low-altitude model holds in "
                             f"[{MIN_ALTITUDE_FT * FT:.2f}, {MAX_ALTITUDE_FT * FT:.1f}] m")
        sigma_w = 0.1 * W20_KNOTS[intensity] * KNOT
        k = 0.177 + 0.000823 * h
        return cls(L_u=h / k**1.2 * FT, L_w=h * FT, sigma_u=sigma_w / k**0.4, sigma_w=sigma_w)

    def psd_u(self, omega: np.ndarray) -> np.ndarray:
        """Phi_u, (m/s)^2 per rad/m."""
        return self.sigma_u**2 * (2.0 * self.L_u / math.pi) / (1.0 + (self.L_u * omega) ** 2)

    def psd_w(self, omega: np.ndarray) -> np.ndarray:
        """Phi_w, (m/s)^2 per rad/m."""
        return _transverse(self.sigma_w, self.L_w, omega)

    def psd_v(self, omega: np.ndarray) -> np.ndarray:
        """Phi_v, the lateral component's, (m/s)^2 per rad/m: the transverse form on the
        along-track scale and intensity."""
        return _transverse(self.sigma_u, self.L_u, omega)


def _transverse(sigma: float, scale: float, omega: np.ndarray) -> np.ndarray:
    """The Dryden spectrum of a component across the flight path, (m/s)^2 per rad/m."""
    z2 = (scale * omega) ** 2
    return sigma**2 * (scale / math.pi) * (1.0 + 3.0 * z2) / (1.0 + z2) ** 2


def _synthesise(psd, n: int, dx: float, rng: np.random.Generator) -> np.ndarray:
    """A stationary random signal on n points dx apart with the one-sided spectrum psd."""
    k = np.arange(1, n // 2 + 1)
    d_omega = 2.0 * math.pi / (n * dx)
    amplitude = np.sqrt(2.0 * psd(k * d_omega) * d_omega)
    spectrum = np.zeros(n // 2 + 1, dtype=complex)
    spectrum[1:] = 0.5 * n * amplitude * np.exp(1j * rng.uniform(0.0, 2.0 * math.pi, len(k)))
    return np.fft.irfft(spectrum, n)


def dryden_field(intensity: str, altitude_m: float, x0_m: float, length_m: float, dx_m: float,
                 seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A frozen Dryden field over [x0, x0 + length): the grid x (m), the horizontal
    component u along +x and the vertical one w (up), m/s; the same seed, the same field."""
    n = _points(length_m, dx_m)
    model = DrydenLowAltitude.at(intensity, altitude_m)
    rng = np.random.default_rng(seed)
    u = _synthesise(model.psd_u, n, dx_m, rng)
    w = _synthesise(model.psd_w, n, dx_m, rng)
    return x0_m + dx_m * np.arange(n), u, w


def dryden_lateral(intensity: str, altitude_m: float, x0_m: float, length_m: float, dx_m: float,
                   seed: int) -> np.ndarray:
    """The lateral component v (along +y, m/s) of the frozen Dryden field dryden_field gives
    for the same arguments, on its grid: from a stream of its own, so that the along-track
    and vertical components of a seed stay what they are."""
    n = _points(length_m, dx_m)
    model = DrydenLowAltitude.at(intensity, altitude_m)
    return _synthesise(model.psd_v, n, dx_m, np.random.default_rng((seed, 1)))


def _points(length_m: float, dx_m: float) -> int:
    """How many grid points dx_m apart cover length_m; refuses a grid of fewer than 4."""
    if not (length_m > 0 and dx_m > 0 and length_m >= 4 * dx_m):
        raise ValueError(f"length_m = {length_m:g}, dx_m = {dx_m:g}: need dx_m > 0 and length_m >= 4 dx_m")
    return int(math.ceil(length_m / dx_m))


def one_minus_cosine(x: np.ndarray, amplitude_mps: float, length_m: float, x0_m: float) -> np.ndarray:
    """The discrete gust A/2 (1 - cos(2 pi (x - x0) / L)) on [x0, x0 + L], zero elsewhere."""
    if not length_m > 0:
        raise ValueError(f"length_m = {length_m:g}: the gust's length must be > 0 m")
    s = (np.asarray(x, dtype=float) - x0_m) / length_m
    return np.where((s >= 0) & (s <= 1), 0.5 * amplitude_mps * (1.0 - np.cos(2.0 * math.pi * s)), 0.0)
