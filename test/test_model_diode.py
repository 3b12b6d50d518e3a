"""DT-670 diode sensor: curve values, round trip, noise (off exact, on seeded), ADC, faults."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from cryocooler_ros.model.diode import DiodeSensor
from cryocooler_ros.model.params import PlantParams

ROOT = Path(__file__).resolve().parent.parent
PARAMS = PlantParams.load(ROOT / "config" / "plant.yaml")
CURVE = ROOT / "config" / "dt670_curve.csv"


def sensor(**changes) -> DiodeSensor:
    return DiodeSensor(PARAMS.with_values(**changes) if changes else PARAMS, curve_path=CURVE)


def test_curve_matches_the_published_points_and_slopes():
    s = sensor()
    assert s.temperature_to_voltage(150.0) == pytest.approx(0.88911, abs=1e-9)
    assert s.curve.sensitivity_v_per_k(150.0) == pytest.approx(-2.05e-3, rel=1e-9)
    assert s.temperature_to_voltage(300.0) == pytest.approx(0.55964, abs=1e-9)
    assert s.temperature_to_voltage(77.35) == pytest.approx(1.02759, abs=1e-9)
    t = np.linspace(1.4, 300.0, 5000)
    assert np.all(np.diff(s.curve.voltage(t)) < 0)


def test_round_trip_is_exact():
    s = sensor()
    for t in np.linspace(2.0, 299.0, 200):
        assert s.voltage_to_temperature(s.temperature_to_voltage(float(t))) == pytest.approx(t, abs=1e-9)


def test_noise_off_reads_within_half_an_lsb():
    s = sensor(sensor__noise_enabled=False)
    for t in (80.0, 139.0, 151.26, 250.0):
        r = s.read(t)
        assert r.valid
        half_lsb_k = 0.5 * s.lsb_v / abs(s.curve.sensitivity_v_per_k(t))
        assert abs(r.temperature_k - t) <= half_lsb_k * 1.001
    exact = sensor(sensor__noise_enabled=False, sensor__adc_bits=0)
    assert exact.read(151.26).temperature_k == pytest.approx(151.26, abs=1e-9)


def test_noise_on_is_seeded_and_has_the_configured_size():
    a, b = sensor(sensor__adc_bits=0), sensor(sensor__adc_bits=0)
    ra = [a.read(150.0).voltage_v for _ in range(2000)]
    rb = [b.read(150.0).voltage_v for _ in range(2000)]
    assert ra == rb
    assert np.std(ra) == pytest.approx(PARAMS.sensor__noise_rms_v, rel=0.1)
    c = sensor(sensor__adc_bits=0, sensor__seed=1)
    assert [c.read(150.0).voltage_v for _ in range(5)] != ra[:5]


@pytest.mark.parametrize("voltage", [0.3, 1.9, float("nan"), float("inf"), -1.0])
def test_voltage_outside_the_curve_is_invalid_not_an_exception(voltage):
    r = sensor().convert(voltage)
    assert not r.valid and math.isnan(r.temperature_k)


@pytest.mark.parametrize("true_k", [0.5, 400.0, float("nan")])
def test_temperature_outside_the_curve_reads_invalid(true_k):
    r = sensor().read(true_k)
    assert not r.valid and math.isnan(r.temperature_k)
