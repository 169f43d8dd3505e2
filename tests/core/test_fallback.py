from __future__ import annotations

import pytest

from drivectl.core.fallback import FallbackPi, gains_from_model
from drivectl.core.zoh import discretize


def run(pi: FallbackPi, a: float, b: float, d: float, r: float, n: int) -> list[float]:
    y, out = 0.0, []
    for _ in range(n):
        u = pi.command(r, y)
        y = a * y + b * u + d
        out.append(y)
    return out


def test_pole_cancelling_gains_track_the_true_plant() -> None:
    p = discretize(0.020, 0.080, 0.500, 0.040, 0.02)
    pi = FallbackPi(gains_from_model(p.a, p.b, 0.02, 0.4), 5.0, 0.02)
    ys = run(pi, *p, r=6.0, n=500)
    assert ys[-1] == pytest.approx(6.0, abs=1e-3)


@pytest.mark.parametrize("scale", [0.3, 3.0])
def test_gains_from_a_wrong_model_are_still_stable_and_track(scale: float) -> None:
    p = discretize(0.020, 0.080, 0.500, 0.040, 0.02)
    pi = FallbackPi(gains_from_model(0.80, p.b * scale, 0.02, 0.4), 5.0, 0.02)
    ys = run(pi, *p, r=6.0, n=3000)
    assert max(abs(y) for y in ys) < 20.0
    assert ys[-1] == pytest.approx(6.0, abs=1e-2)


def test_anti_windup_recovers_quickly_after_saturation() -> None:
    p = discretize(0.020, 0.080, 0.500, 0.040, 0.02)
    pi = FallbackPi(gains_from_model(p.a, p.b, 0.02, 0.2), 1.0, 0.02)
    run(pi, *p, r=100.0, n=500)  # unreachable: saturated for 10 s
    assert abs(pi.integral) <= 1.0 + 1e-9


def test_bumpless_first_output_equals_the_applied_command() -> None:
    pi = FallbackPi(gains_from_model(0.9, 0.3, 0.02, 0.4), 5.0, 0.02)
    pi.bumpless(1.234, reference=4.0, y=3.5)
    assert pi.command(4.0, 3.5) == pytest.approx(1.234)
