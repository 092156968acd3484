"""Paper 002's comparison with the stepper read as a step rate (host.control.step_rate_plant): one scale
fitted so the Ziegler-Nichols run rises in 70 s (in-sample), the two-stage rise predicted, and the closed
form that explains the prediction.  The paper's 25 s is NOT reproduced; this test pins that finding (it
fails if the model changes so that the prediction moves, and then docs/validation/control.md must too)."""
from __future__ import annotations

import math

import pytest

from host.control.step_rate_plant import (
    OUTPUT_LIMIT,
    PAPER_TWO_STAGE_RISE_S,
    PAPER_ZN_RISE_S,
    STEP_N,
    closed_loop,
    simulate,
)

# The fit in closed form: the ZN output is at its limit for the whole 10-90 % rise (checked below), so
# the tension ramps at K u_max and the rise is 0.8 x 3 N / (K u_max).  K = k g (N/s per controller unit).
K_FIT = 0.8 * STEP_N / (OUTPUT_LIMIT * PAPER_ZN_RISE_S)


def test_zn_fitted_to_70_s_and_the_two_stage_rise_predicted():
    zn = simulate("zn", K_FIT, duration_s=200.0, rate_hz=20.0)
    assert zn.rise_time_s == pytest.approx(PAPER_ZN_RISE_S, rel=0.10)          # fitted (in-sample)
    two = simulate("two_stage", K_FIT, duration_s=200.0, rate_hz=20.0)                       # predicted
    # the paper's 25 s is not reached: a larger Kp cannot speed up a rise the output limit already sets
    assert two.rise_time_s == pytest.approx(zn.rise_time_s, rel=0.02)
    assert abs(two.rise_time_s - PAPER_TWO_STAGE_RISE_S) / PAPER_TWO_STAGE_RISE_S > 0.2
    assert zn.overshoot_pct > 5.0 and two.overshoot_pct > 5.0                 # and neither settles quickly


def test_unsaturated_the_speed_is_set_by_ki_alone():
    """Without the output limit: w_n = sqrt(K Ki / (1 + K Kd)) for both laws; Kp only changes zeta."""
    k = 7.075e-5       # the unlimited loop's K for a 70 s ZN rise (fit_rate_scale(5000, output_limit=1e9) x 5000)
    wn_zn, z_zn = closed_loop(k, 0.15)
    wn_two, z_two = closed_loop(k, 1.0)
    assert wn_zn == wn_two == pytest.approx(math.sqrt(k * 3.0 / (1 + k * 0.15)))
    assert z_two == pytest.approx(z_zn / 0.15) and z_two < 0.01               # nearly undamped either way
    zn = simulate("zn", k, duration_s=260.0, output_limit=1e9, rate_hz=20.0)
    two = simulate("two_stage", k, duration_s=260.0, output_limit=1e9, rate_hz=20.0)
    assert zn.rise_time_s == pytest.approx(70.0, rel=0.1)
    assert two.rise_time_s == pytest.approx(zn.rise_time_s, rel=0.02)
    assert zn.overshoot_pct > 90.0                                            # "minimal oscillation" it is not
