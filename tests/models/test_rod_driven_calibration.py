"""Paper 000: calibration on the 3 N series, validation on the 1 N series (§5.4-5.5)."""
from __future__ import annotations

import pytest

from models.rod_driven.calibration import (
    MEASURED_1N,
    MEASURED_3N,
    PAPER_STIFFNESS_RATIO_3N_2A,
    calibrate,
    predict,
    stiffness_ratio,
)
from models.rod_driven.presets import CALIBRATED_3N, yang_sma, yang_sma_uncalibrated


@pytest.fixture(scope="module")
def robot():
    return yang_sma()


def test_stiffness_ratio_at_3n_between_0a_and_2a_reproduces_287_percent(robot):
    ratio = stiffness_ratio(robot, load_n=3.0, current_a=2.0)
    assert ratio == pytest.approx(PAPER_STIFFNESS_RATIO_3N_2A, rel=0.10)


def test_validation_level_1n_series_within_15_percent(robot):
    """The 1 N series was not used for fitting: it is the test."""
    model = predict(robot, MEASURED_1N)
    for key, measured in MEASURED_1N.items():
        assert model[key] == pytest.approx(measured, rel=0.15), key


def test_1n_series_decreases_monotonically_with_current(robot):
    model = predict(robot, MEASURED_1N)
    values = [model[(1.0, c)] for c in (0.0, 0.5, 1.0, 2.0)]
    assert values == sorted(values, reverse=True)


def test_calibration_reproduces_the_preset_values():
    """Re-running the fit from the uncalibrated robot gives the values stored in the preset."""
    res = calibrate(yang_sma_uncalibrated(), MEASURED_3N)
    assert res.success
    for name, value in CALIBRATED_3N.items():
        assert res.values[name] == pytest.approx(value, rel=2e-3, abs=1e-3), name
    for key, r in res.residuals.items():
        assert abs(r) < 0.02, key  # 4 points, 4 + 1 parameters: the fitted level is matched
