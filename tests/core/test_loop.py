"""The per-sample loop: indexing, the delay-aware regressor and predictor, invariants."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivectl.config import DriveConfig, Scenario, load_drive_config, load_scenario, with_kind
from drivectl.core.estimators import NormalizedGradient
from drivectl.core.loop import AdaptiveLoop, LoopSettings, Mode, StepResult
from drivectl.core.reference import ReferenceProfile, Segment, Sine, Sines
from drivectl.core.reference_model import ReferenceModel
from drivectl.core.zoh import DiscretePlant, ParameterBox, discretize
from drivectl.plant import MotorSegment
from drivectl.sim import simulate

ROOT = Path(__file__).resolve().parents[2]
BOX = ParameterBox(0.0, 0.9995, 0.05, 1.50, -1.50, 1.50)
TRUE = discretize(0.020, 0.080, 0.500, 0.040, 0.02)
# rich multisine through zero (reversals excite the constant direction too)
MULTISINE = ReferenceProfile(
    (
        Segment(
            math.inf,
            Sines(1.0, (Sine(2.0, 0.30), Sine(1.5, 0.77, 0.4), Sine(1.0, 1.9, 1.1))),
        ),
    )
)


def _delay_case(
    duration_s: float, control_delay: int, initial: DiscretePlant, dead_zone: float
) -> tuple[Scenario, DriveConfig]:
    lesson = load_scenario(ROOT / "config/scenarios/lesson.yaml")
    plant = dataclasses.replace(
        lesson.plant,
        segments=(MotorSegment(0.0, 0.020, 0.080, 0.500, 0.040),),
        measurement_noise_std=0.0,
        process_noise_std=0.0,
        encoder_quantum=0.0,
        input_delay_samples=1,
    )
    scenario = dataclasses.replace(
        lesson, duration_s=duration_s, plant=plant, reference=MULTISINE, settle_time_s=0.0
    )
    drive = load_drive_config(ROOT / "config/drive.yaml")
    drive = dataclasses.replace(
        drive,
        # the lesson's law: its dead zone makes "no adaptation" a sharp check of the timing
        # (and every sample's regression, at rest too: the indexing is what is checked)
        estimator=dataclasses.replace(
            with_kind(drive.estimator, "normalized_gradient"),
            initial=initial,
            dead_zone=dead_zone,
            rest_speed_rad_s=0.0,
        ),
        control=dataclasses.replace(drive.control, input_delay_samples=control_delay),
        # the delay-blind loop itself, not the guard that holds it in FALLBACK
        service=dataclasses.replace(
            drive.service,
            safety=dataclasses.replace(drive.service.safety, delay_mismatch="warn"),
        ),
    )
    return scenario, drive


def run_direct(
    initial: DiscretePlant, control_delay: int, n_samples: int, plant_delay: int = 1
) -> dict[str, np.ndarray]:
    """The core loop against the noise-free delayed plant, without the wire (exact floats)."""
    rm = ReferenceModel.from_time_constant(0.20, 0.02)
    est = NormalizedGradient(0.55, 1.0, 0.015, BOX, initial)
    loop = AdaptiveLoop(LoopSettings(rm, 5.0, BOX.b_min, control_delay), est)
    pending = [0.0] * plant_delay
    y = 0.0
    rows = []
    for k in range(n_samples + 1):
        r = MULTISINE.value_at(k * 0.02)
        res = loop.step(y, r, MULTISINE.value_at((k + control_delay) * 0.02))
        rows.append((y, *res))
        pending.append(res.command)
        v = pending.pop(0)
        y = TRUE.a * y + TRUE.b * v + TRUE.d
    table = np.array(rows, dtype=float)
    names = ("velocity", *StepResult._fields)
    return {name: table[:, i] for i, name in enumerate(names)}


def test_delay_aware_core_with_true_parameters_matches_the_model_exactly() -> None:
    c = run_direct(TRUE, 1, 1500)
    assert np.max(np.abs(c["prediction_error"][1:])) <= 1e-12
    assert not c["adapted"].any()
    for key, value in zip(("a_hat", "b_hat", "d_hat"), TRUE, strict=True):
        assert np.all(c[key] == value)
    assert not c["saturated"].any()
    e = c["velocity"] - c["reference_model"]
    am = ReferenceModel.from_time_constant(0.2, 0.02).a_m
    assert np.max(np.abs(e[2:] - am * e[1:-1])) <= 1e-9
    assert np.max(np.abs(e[1:])) > 1e-3  # e[1] = d - b_m r[0] is not zero: a real check


def test_delay_aware_pipeline_matches_the_model_to_the_codec_resolution() -> None:
    result = simulate(*_delay_case(30.0, 1, TRUE, 0.015))
    c = result.columns
    # feedback and torque travel at 1e-5 resolution: the prediction stays inside the dead zone
    assert np.max(np.abs(c["prediction_error"][1:])) <= 5e-5
    assert not c["adapted"].any()
    e = c["velocity"] - c["reference_model"]
    am = ReferenceModel.from_time_constant(0.2, 0.02).a_m
    assert np.max(np.abs(e[2:] - am * e[1:-1])) <= 5e-5


def test_delay_blind_loop_on_a_delayed_plant_mispredicts_and_drifts() -> None:
    result = simulate(*_delay_case(30.0, 0, TRUE, 0.015))
    c = result.columns
    assert np.nanmax(np.abs(c["prediction_error"])) > 0.05
    assert c["adapted"].sum() > 10
    drift = np.abs(np.array([c["a_hat"][-1], c["b_hat"][-1], c["d_hat"][-1]]) - np.array(TRUE))
    assert drift.max() > 1e-2


def test_delay_aware_prediction_error_is_at_most_half_the_blind_one() -> None:
    wrong = DiscretePlant(0.80, 0.35, 0.0)

    def tail_rms(delay: int) -> float:
        # noise-free data: no dead zone is needed, so none is used
        c = simulate(*_delay_case(300.0, delay, wrong, 0.0)).columns
        tail = c["prediction_error"][c["time_s"] >= 280.0]
        return float(np.sqrt(np.mean(tail**2)))

    aware, blind = tail_rms(1), tail_rms(0)
    assert blind > 1e-3  # the delay-blind estimate stays biased
    assert aware <= 0.5 * blind, (aware, blind)


def test_step_completes_the_previous_regression_first() -> None:
    est = NormalizedGradient(0.55, 1.0, 0.0, BOX, DiscretePlant(0.8, 0.35, 0.0))
    loop = AdaptiveLoop(LoopSettings(ReferenceModel(0.9, 0.1), 5.0, 0.05), est)
    first = loop.step(1.0, 2.0)
    assert math.isnan(first.prediction_error) and not first.adapted
    second = loop.step(1.5, 2.0)
    assert second.prediction_error == pytest.approx(1.5 - (0.8 * 1.0 + 0.35 * first.command))
    assert second.adapted
    assert second.a_hat != 0.8


def test_delayed_regressor_pairs_y_with_the_applied_input() -> None:
    est = NormalizedGradient(0.55, 1.0, 0.0, BOX, DiscretePlant(0.8, 0.35, 0.0))
    loop = AdaptiveLoop(LoopSettings(ReferenceModel(0.9, 0.1), 5.0, 0.05, 1), est)
    r0 = loop.step(0.0, 1.0)
    assert r0.applied == 0.0  # nothing was sent before sample 0
    r1 = loop.step(0.0, 1.0)
    assert r1.applied == r0.command
    # regression of sample 0: y0 = 0 with u[-1] = 0, so the prediction is d_hat = 0
    assert r1.prediction_error == pytest.approx(0.0)


@settings(max_examples=200)
@given(
    ys=st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=1, max_size=40),
    r=st.floats(-1e6, 1e6),
    delay=st.integers(0, 3),
    limit=st.floats(0.01, 100.0),
    step_limit=st.one_of(st.just(math.inf), st.floats(1e-3, 10.0)),
    coulomb_share=st.one_of(st.just(0.0), st.floats(0.0, 0.99)),
)
def test_loop_commands_are_always_finite_and_limited(
    ys: list[float], r: float, delay: int, limit: float, step_limit: float, coulomb_share: float
) -> None:
    est = NormalizedGradient(1.5, 0.1, 0.0, BOX, DiscretePlant(0.8, 0.35, 0.0))
    settings = LoopSettings(
        ReferenceModel(0.9, 0.1), limit, 0.05, delay, step_limit, 0.05, coulomb_share * limit
    )
    loop = AdaptiveLoop(settings, est)
    u_prev = 0.0
    for y in ys:
        res = loop.step(y, r)
        assert math.isfinite(res.command)
        assert abs(res.command) <= limit
        assert abs(res.command - u_prev) <= step_limit * (1 + 1e-12)
        assert BOX.contains(res.a_hat, res.b_hat, res.d_hat)
        u_prev = res.command


@settings(max_examples=100)
@given(
    ys=st.lists(st.floats(-50, 50) | st.just(math.nan), min_size=1, max_size=30),
    delay=st.integers(0, 2),
)
def test_step_is_observe_then_command(ys: list[float], delay: int) -> None:
    def make() -> AdaptiveLoop:
        est = NormalizedGradient(0.55, 1.0, 0.01, BOX, DiscretePlant(0.8, 0.35, 0.0))
        return AdaptiveLoop(LoopSettings(ReferenceModel(0.9, 0.1), 5.0, 0.05, delay, 0.5), est)

    fused, split = make(), make()
    for k, y in enumerate(ys):
        r = math.sin(0.3 * k)
        one = fused.step(y, r)
        split.observe(y)
        two = split.command(y, r)
        assert [v for v in one if v == v] == [v for v in two if v == v]  # nan-free fields equal
        assert [v != v for v in one] == [v != v for v in two]


def test_the_mode_sets_the_estimator_and_its_background_learner() -> None:
    est = NormalizedGradient(0.55, 1.0, 0.0, BOX, DiscretePlant(0.8, 0.35, 0.0))
    loop = AdaptiveLoop(LoopSettings(ReferenceModel(0.9, 0.1), 5.0, 0.05), est)
    assert loop.mode is Mode.ADAPT and not est.frozen and loop.shadow is None
    loop.set_mode(Mode.BACKGROUND)
    learner = loop.shadow
    assert est.frozen and learner is not None and not learner.frozen
    assert learner.theta == est.theta and learner is not est
    for k in range(20):
        loop.step(math.sin(0.4 * k), 1.0)
    assert est.theta == DiscretePlant(0.8, 0.35, 0.0)  # held
    assert learner.theta != est.theta  # learnt from the same regressions
    loop.set_mode(Mode.HOLD)
    assert est.frozen and loop.shadow is None
    loop.set_mode(Mode.ADAPT)
    assert not est.frozen


def test_only_the_loop_writes_an_estimators_frozen_flag() -> None:
    import ast

    package = Path(__file__).resolve().parents[2] / "drivectl"
    writers = set()
    for path in package.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            targets = node.targets if isinstance(node, ast.Assign) else []
            for t in targets:
                if isinstance(t, ast.Attribute) and t.attr in ("frozen", "shadow"):
                    root = t.value
                    while isinstance(root, ast.Attribute):
                        root = root.value
                    own = isinstance(root, ast.Name) and root.id in ("self", "twin")
                    if not own or path.parent.name != "core":
                        writers.add(f"{path.relative_to(package)}:{node.lineno}")
    # the loop sets its estimator's and its learner's; an estimator sets its own (its
    # copies' in copy(), its inner estimator's); nothing else does
    assert writers, "the scan sees the loop's own write of its learner's flag"
    assert all(w.startswith("core/loop.py:") for w in writers), writers


def test_at_rest_and_asked_to_be_there_is_nothing_to_learn() -> None:
    """The rest gate: no regression while the speeds before and after and the reference
    model's are all within rest_speed of zero (stiction would teach b = 0); one while the
    reference moves on and the motor sticks (the model needs more torque)."""
    rm = ReferenceModel.from_time_constant(0.20, 0.02)
    settings = LoopSettings(rm, 5.0, BOX.b_min, rest_speed=0.05)

    def loop() -> AdaptiveLoop:
        return AdaptiveLoop(settings, NormalizedGradient(0.55, 1.0, 0.0, BOX, TRUE))

    resting = loop()
    for _ in range(20):
        res = resting.step(0.01, 0.0)  # within 0.05 of zero, the reference zero
    assert not res.adapted and resting.estimator.theta == TRUE
    stuck = loop()
    for _ in range(20):
        res = stuck.step(0.0, 6.0)  # asked for 6 rad/s, held at zero
    assert res.adapted and stuck.estimator.theta != TRUE


def test_coulomb_friction_is_added_against_the_motion_and_taken_out_of_the_regression() -> None:
    """control.coulomb_friction: the law's command gains +-fc in the direction of the speed
    it asks for (linear within +-rest_speed: none at rest), and the estimator regresses on
    the command less fc times the sign of the sample's mean measured speed (``psi_u``, the
    regressor it met; its prediction error says the same)."""
    rm = ReferenceModel.from_time_constant(0.20, 0.02)
    fc = 0.3

    def pair() -> tuple[AdaptiveLoop, AdaptiveLoop]:
        made = []
        for c in (0.0, fc):
            est = NormalizedGradient(0.55, 1.0, 0.0, BOX, TRUE)
            est.frozen = True  # (the same estimates in both: the commands compare)
            settings = LoopSettings(rm, 5.0, BOX.b_min, rest_speed=0.05, coulomb=c)
            made.append(AdaptiveLoop(settings, est))
        return made[0], made[1]

    plain, comp = pair()
    for y, r, extra in ((2.0, 5.0, fc), (-2.0, -5.0, -fc), (0.0, 0.0, 0.0)):
        assert comp.step(y, r).command == pytest.approx(plain.step(y, r).command + extra)
    plain, comp = pair()
    a_m, b_m = rm
    y_wanted = a_m * 0.0 + b_m * 0.2  # within rest_speed: a share of fc
    assert comp.step(0.0, 0.2).command == pytest.approx(
        plain.step(0.0, 0.2).command + fc * y_wanted / 0.05
    )
    # the regression: the command less the friction at the mean speed of the sample
    loop = pair()[1]
    a, b, d = TRUE
    first = loop.step(1.0, 2.0)
    after = loop.step(3.0, 2.0)
    assert loop.psi_u == pytest.approx(first.command - fc)
    assert after.prediction_error == pytest.approx(3.0 - (a * 1.0 + b * (first.command - fc) + d))
    second = loop.step(-1.0, -2.0)  # (3 -> -1: mean speed +1, against the positive way)
    assert loop.psi_u == pytest.approx(after.command - fc)
    loop.step(-1.02, -2.0)  # mean speed -1.01: against the negative way
    assert loop.psi_u == pytest.approx(second.command + fc)


def test_a_coulomb_friction_beyond_the_torque_limit_is_refused() -> None:
    rm = ReferenceModel(0.9, 0.1)
    with pytest.raises(ValueError, match="Coulomb friction"):
        LoopSettings(rm, 1.0, 0.05, coulomb=1.0)
