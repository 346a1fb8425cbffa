"""The wind the planner does not know: Dryden turbulence of MIL-F-8785C (low altitude) as
frozen fields (along-track, vertical and lateral), and the 1 - cosine gust."""

import math

import numpy as np
import pytest

from towcable.flight.turbulence import DrydenLowAltitude, dryden_field, dryden_lateral, one_minus_cosine


def test_low_altitude_scales_and_intensities_match_the_specification():
    """Moderate turbulence (W20 = 30 kt) at 100 ft, worked by hand: sigma_w = 3 kt,
    L_w = 100 ft, L_u = 100 / 0.2593^1.2 ft, sigma_u = sigma_w / 0.2593^0.4."""
    m = DrydenLowAltitude.at("moderate", 100 * 0.3048)
    k = 0.177 + 0.000823 * 100
    assert m.sigma_w == pytest.approx(3 * 1852 / 3600, rel=1e-12)
    assert m.L_w == pytest.approx(30.48, rel=1e-12)
    assert m.L_u == pytest.approx(100 / k**1.2 * 0.3048, rel=1e-12) and 150 < m.L_u < 160
    assert m.sigma_u == pytest.approx(m.sigma_w / k**0.4, rel=1e-12) and 2.6 < m.sigma_u < 2.7


@pytest.mark.parametrize("component", ["u", "w", "v"])
def test_each_spectrum_integrates_to_its_intensity_squared(component):
    m = DrydenLowAltitude.at("severe", 60.0)
    L, sigma = (m.L_w, m.sigma_w) if component == "w" else (m.L_u, m.sigma_u)  # lateral: the along-track's
    psd = {"u": m.psd_u, "w": m.psd_w, "v": m.psd_v}[component]
    omega = np.concatenate([[0.0], np.geomspace(1e-6 / L, 1e6 / L, 200001)])
    tail = 2 * sigma**2 / (math.pi * L * omega[-1]) if component == "u" else 3 * sigma**2 / (math.pi * L * omega[-1])
    assert np.trapezoid(psd(omega), omega) + tail == pytest.approx(sigma**2, rel=1e-6)


def test_a_field_has_exactly_the_spectrum_s_power_at_every_frequency_and_its_variance():
    """Only the phases are random: every realisation carries the spectrum's power in each band."""
    m = DrydenLowAltitude.at("moderate", 30.0)
    x, u, w = dryden_field("moderate", 30.0, 0.0, 4000.0, 1.0, seed=7)
    n, d_omega = len(x), 2 * math.pi / (len(x) * 1.0)
    omega = d_omega * np.arange(1, n // 2)
    for signal, psd in ((u, m.psd_u), (w, m.psd_w)):
        amplitude = 2 * np.abs(np.fft.rfft(signal))[1:n // 2] / n
        assert amplitude == pytest.approx(np.sqrt(2 * psd(omega) * d_omega), rel=1e-9)
        assert np.mean(signal) == pytest.approx(0.0, abs=1e-12)
    # what a 4 km record misses is the waves longer than it: 2 % of w's power (L_w = 30 m),
    # 8 % of u's (L_u = 152 m)
    assert np.var(w) == pytest.approx(m.sigma_w**2, rel=0.03)
    assert np.var(u) == pytest.approx(m.sigma_u**2, rel=0.1)


def test_the_lateral_component_has_exactly_its_spectrum_s_power_from_a_stream_of_its_own():
    m = DrydenLowAltitude.at("moderate", 30.0)
    x, u, w = dryden_field("moderate", 30.0, 0.0, 4000.0, 1.0, seed=7)
    v = dryden_lateral("moderate", 30.0, 0.0, 4000.0, 1.0, seed=7)
    n, d_omega = len(x), 2 * math.pi / (len(x) * 1.0)
    omega = d_omega * np.arange(1, n // 2)
    amplitude = 2 * np.abs(np.fft.rfft(v))[1:n // 2] / n
    assert len(v) == n and amplitude == pytest.approx(np.sqrt(2 * m.psd_v(omega) * d_omega), rel=1e-9)
    # the transverse form on the along-track scale: more power than u's at the short waves
    assert m.psd_v(10.0 / m.L_u) > 1.4 * m.psd_u(10.0 / m.L_u)
    assert abs(np.corrcoef(u, v)[0, 1]) < 0.2 and abs(np.corrcoef(w, v)[0, 1]) < 0.2
    assert np.array_equal(v, dryden_lateral("moderate", 30.0, 0.0, 4000.0, 1.0, seed=7))


def test_the_same_seed_gives_the_same_field_and_another_seed_another():
    a, b, c = (dryden_field("light", 50.0, 100.0, 800.0, 2.0, seed=s) for s in (3, 3, 4))
    assert all(np.array_equal(p, q) for p, q in zip(a, b))
    assert not np.allclose(a[1], c[1]) and np.array_equal(a[0], c[0]) and a[0][0] == 100.0


def test_one_minus_cosine_gust_rises_to_its_amplitude_midway_and_vanishes_outside():
    x = np.linspace(-100.0, 400.0, 5001)
    g = one_minus_cosine(x, -8.0, 120.0, 50.0)
    assert g[np.argmin(np.abs(x - 110.0))] == pytest.approx(-8.0)
    assert np.all(g[(x < 50.0) | (x > 170.0)] == 0.0) and np.min(g) >= -8.0
    assert np.max(np.abs(np.diff(g))) < 8.0 * 2 * math.pi / 120.0 * 0.1  # continuous: no jump at its ends


@pytest.mark.parametrize("call, message", [
    (lambda: DrydenLowAltitude.at("storm", 30.0), "intensity = 'storm': allowed values are light, moderate, severe"),
    (lambda: DrydenLowAltitude.at("light", 1.0), r"altitude_m = 1: the low-altitude model holds in \[3.05, 304.8\] m"),
    (lambda: dryden_field("light", 30.0, 0.0, 3.0, 1.0, seed=1), "need dx_m > 0 and length_m >= 4 dx_m"),
    (lambda: one_minus_cosine(np.zeros(3), 1.0, 0.0, 0.0), "the gust's length must be > 0 m"),
])
def test_bad_wind_values_are_refused_naming_them(call, message):
    with pytest.raises(ValueError, match=message):
        call()
