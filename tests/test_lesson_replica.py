"""The lesson's own Python case study, sample for sample, through drivectl.core.

The lesson's draw order per sample k: measurement noise for y_meas[k] (a
redraw that overwrites the value from the end of the previous sample), process
noise for y[k+1], measurement noise for y_meas[k+1].  The estimator's target is
the first draw of y_meas[k+1]; the next command uses the redraw.
"""

from __future__ import annotations

import numpy as np
import pytest

from drivectl.core.estimators import NormalizedGradient
from drivectl.core.loop import AdaptiveLoop, LoopSettings
from drivectl.core.reference_model import ReferenceModel
from drivectl.core.zoh import DiscretePlant, ParameterBox, discretize

TS = 0.02


def lesson_reference(t: float) -> float:
    if t < 2:
        return 0.0
    if t < 8:
        return 6.0
    if t < 14:
        return 10.0
    if t < 20:
        return 4.0
    if t < 26:
        return 7.0 + 2.0 * np.sin(2 * np.pi * 0.40 * (t - 20))
    return float(
        7.0 + 1.5 * np.sin(2 * np.pi * 0.65 * (t - 26)) + 0.6 * np.sin(2 * np.pi * 1.35 * (t - 26))
    )


def run_replica() -> tuple[float, DiscretePlant]:
    before = discretize(0.020, 0.080, 0.500, 0.040, TS)
    after = discretize(0.032, 0.100, 0.450, 0.100, TS)
    rm = ReferenceModel.from_time_constant(0.20, TS)
    box = ParameterBox(0.0, 0.9995, 0.05, 1.50, -1.50, 1.50)
    est = NormalizedGradient(0.55, 1.0, 0.015, box, DiscretePlant(0.80, 0.35, 0.0))
    loop = AdaptiveLoop(LoopSettings(rm, 5.0, box.b_min), est)
    rng = np.random.default_rng(14)
    n, q, sigma_m, sigma_p = 1500, 0.01, 0.004, 0.001

    def measure(v: float) -> float:
        return float(q * np.round((v + rng.normal(0.0, sigma_m)) / q))

    y = np.zeros(n + 1)
    y_m = np.zeros(n + 1)
    for k in range(n):
        t = k * TS
        a, b, d = before if t < 15 else after
        y_meas_k = measure(y[k])  # the redraw
        r = lesson_reference(t)
        u = loop.command(y_meas_k, r).command
        y[k + 1] = a * y[k] + b * u + d + rng.normal(0.0, sigma_p)
        y_meas_next = measure(y[k + 1])  # first draw: the estimator's target
        loop.observe(y_meas_next)
        y_m[k + 1] = rm.a_m * y_m[k] + rm.b_m * r
    e = y - y_m
    return float(np.sqrt(np.mean(e[100:] ** 2))), est.theta


def test_lesson_case_study_reproduced_to_1e_9() -> None:
    rms, theta = run_replica()
    assert rms == pytest.approx(0.0932903944, abs=1e-9)
    assert theta.a == pytest.approx(0.8803097307, abs=1e-9)
    assert theta.b == pytest.approx(0.4754975507, abs=1e-9)
    assert theta.d == pytest.approx(0.0373585290, abs=1e-9)
