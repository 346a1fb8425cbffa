"""The sensor models: noise and bias statistics, latency, rates, seeding and the presets'
conversions (CEP to sigma, quantisation to noise)."""

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from towcable.flight.sensors import (CEP_PER_SIGMA, Sensor, SensorSuite, SignalHistory, default_suite, gnss,
                                     load_cell, winch_encoder)
from towcable.flight.guidance_options import GuidanceOptions

Z = 3.29  # two-sided 99.9 % normal quantile: the statistical tests' band


def history(signal=lambda t: 0.0, names=("a", "b"), t1=10.0, dt=0.01) -> SignalHistory:
    """True signals, each signal(t), recorded every dt (s) over [0, t1] s."""
    h = SignalHistory()
    for t in np.arange(0.0, t1 + dt / 2, dt):
        h.append(float(t), {name: signal(t) for name in names})
    return h


def test_noise_matches_sigma_within_chi_square_band():
    sigma = (0.5, 2.0)
    stream = SensorSuite((Sensor("s", ("a", "b"), 1000.0, sigma),)).start(np.random.default_rng(1))
    values = np.array([m.values for m in stream.measure(10.0, history())])
    n = len(values)
    # (n - 1) s^2 / sigma^2 is chi-square with n - 1 dof: mean n - 1, sd sqrt(2 (n - 1)).
    ratio = values.var(axis=0, ddof=1) / np.square(sigma)
    assert np.all(np.abs(ratio - 1.0) < Z * math.sqrt(2.0 / (n - 1)))
    assert np.all(np.abs(values.mean(axis=0)) < Z * np.array(sigma) / math.sqrt(n))


def test_bias_is_constant_per_flight_and_drawn_with_its_sigma():
    sensor = Sensor("s", ("a",), 10.0, (0.0,), bias=(1.0,), bias_sigma=(0.3,))
    suite = SensorSuite((sensor,))
    biases = []
    for seed in range(400):
        values = [m.values[0] for m in suite.start(np.random.default_rng(seed)).measure(1.0, history())]
        assert np.ptp(values) == 0.0
        biases.append(values[0])
    n = len(biases)
    assert abs(np.mean(biases) - 1.0) < Z * 0.3 / math.sqrt(n)
    assert abs(np.var(biases, ddof=1) / 0.09 - 1.0) < Z * math.sqrt(2.0 / (n - 1))


def test_latency_delays_by_exactly_the_configured_time():
    latency = 0.05
    stream = SensorSuite((Sensor("s", ("a",), 5.0, (0.0,), latency),)).start(np.random.default_rng(0))
    measurements = stream.measure(2.0, history(lambda t: 3.0 * t, ("a",)))
    for m in measurements:
        assert m.t_arrival - m.t_sample == pytest.approx(latency, abs=1e-12)
        assert m.values[0] == pytest.approx(3.0 * m.t_sample, abs=1e-9)  # the truth at the sample time
        assert m.t_arrival <= 2.0
    assert measurements[-1].t_sample == pytest.approx(1.8)  # 2.0 s's sample arrives at 2.05 s


def test_rates_give_the_sample_count_however_the_time_is_chunked():
    suite = default_suite()
    one = suite.start(np.random.default_rng(0)).measure(10.0, history(names=("x_tip", "h_tip", "vx_tip", "vh_tip",
                                                                             "l1", "l1_dot", "tension", "x_a", "h_a",
                                                                             "vx_a", "vh_a")))
    counts = {s.name: sum(m.sensor == s.name for m in one) for s in suite.sensors}
    # Samples at k / rate, k >= 0, arriving by 10 s: floor((10 - latency) rate) + 1.
    assert counts == {s.name: math.floor((10.0 - s.latency_s) * s.rate_hz + 1e-9) + 1 for s in suite.sensors}
    stream = suite.start(np.random.default_rng(0))
    h = history(names=("x_tip", "h_tip", "vx_tip", "vh_tip", "l1", "l1_dot", "tension", "x_a", "h_a", "vx_a", "vh_a"))
    chunked = [m for t in np.linspace(0.37, 10.0, 23) for m in stream.measure(float(t), h)]
    assert len(chunked) == len(one)


def test_the_same_seed_gives_the_same_measurements():
    suite = SensorSuite((replace(gnss("rtk"), signals=("a", "b", "a", "b"), bias_sigma=(1.0,) * 4),))
    runs = [[m.values for m in suite.start(np.random.default_rng(seed)).measure(3.0, history())]
            for seed in (7, 7, 8)]
    assert np.array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])


def test_cep_is_the_median_radius_of_a_circular_gaussian():
    # P(r <= CEP) = 1 - exp(-CEP^2 / (2 sigma^2)) = 1/2.
    assert 1.0 - math.exp(-CEP_PER_SIGMA ** 2 / 2.0) == pytest.approx(0.5)
    r = np.hypot(*np.random.default_rng(0).normal(size=(2, 100_000)))
    assert np.median(r) == pytest.approx(CEP_PER_SIGMA, rel=0.01)
    assert gnss().noise[0] * CEP_PER_SIGMA == pytest.approx(2.5)
    assert gnss("rtk", baseline_m=5000.0).noise[0] * CEP_PER_SIGMA == pytest.approx(0.015)


def test_encoder_noise_is_the_quantisation_error():
    counts = 4096.0
    q = 1.0 / counts
    truth = np.random.default_rng(0).uniform(0.0, 100.0, 200_000)
    error = np.round(truth / q) * q - truth
    assert np.std(error) == pytest.approx(winch_encoder(counts).noise[0], rel=0.01)
    assert load_cell(10_000.0, 2e-3).noise == (20.0,)


@pytest.mark.parametrize("change, field", [({"rate_hz": 0.0}, "rate_hz"), ({"latency_s": -1.0}, "latency_s"),
                                           ({"noise": (1.0,)}, "noise"), ({"bias_sigma": (-1.0, 0.0)}, "bias_sigma"),
                                           ({"phase_s": 0.5}, "phase_s")])
def test_bad_configuration_names_the_field(change, field):
    with pytest.raises(ValueError, match=field):
        replace(Sensor("s", ("a", "b"), 5.0, (1.0, 1.0)), **change)


def test_history_refuses_times_outside_its_span():
    with pytest.raises(ValueError, match="outside"):
        history(t1=1.0).at(("a",), 1.5)
    with pytest.raises(ValueError, match="preset"):
        gnss("dgps")


def test_a_gnss_noise_given_replaces_the_preset_s_on_every_axis_at_its_rate():
    rtk, custom = gnss("rtk"), gnss("rtk", noise=(0.5, 0.1))
    assert custom.noise == (0.5, 0.5, 0.1, 0.1) and custom.rate_hz == rtk.rate_hz
    assert custom.latency_s == rtk.latency_s and custom.signals == rtk.signals
    suite = default_suite("standard", gnss_noise=(2.0, 0.5))
    assert next(s for s in suite.sensors if s.name == "gnss").noise == (2.0, 2.0, 0.5, 0.5)
    with pytest.raises(ValueError, match=r"gnss_noise = \(0.5, -1.0\): allowed position and velocity 1-sigma"):
        GuidanceOptions(gnss_noise=(0.5, -1.0))
    options = GuidanceOptions(estimator="ekf", gnss_noise=(0.5, 0.1))
    assert GuidanceOptions.from_dict(json.loads(json.dumps(options.to_dict()))) == options
