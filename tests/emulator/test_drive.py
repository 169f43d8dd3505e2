from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from drivectl.codec import DrivectlProfile, compile_dbc
from drivectl.config import Scenario, load_scenario
from drivectl.core.zoh import discretize
from drivectl.emulator.drive import DriveEmulator, Truth
from drivectl.plant import MotorSegment

ROOT = Path(__file__).resolve().parents[2]
LAYOUTS = compile_dbc((ROOT / "config/drivectl.dbc").read_text())
SEG = MotorSegment(0.0, 0.020, 0.080, 0.500, 0.040)
PLANT = discretize(0.020, 0.080, 0.500, 0.040, 0.02)


def quiet(delay: int = 0) -> Scenario:
    s = load_scenario(ROOT / "config/scenarios/lesson.yaml")
    plant = dataclasses.replace(
        s.plant,
        segments=(SEG,),
        measurement_noise_std=0.0,
        process_noise_std=0.0,
        encoder_quantum=0.0,
        input_delay_samples=delay,
    )
    return dataclasses.replace(s, plant=plant)


class Bench:
    """The emulator with a controller-side profile to send it commands."""

    def __init__(self, latch: str | None = None, delay: int = 0, **kw: object) -> None:
        self.emu = DriveEmulator(quiet(delay), DrivectlProfile(LAYOUTS, 1), latch=latch, **kw)
        self.ctl = DrivectlProfile(LAYOUTS, 1)
        self.truth: list[Truth] = []

    def advance(self) -> None:
        self.truth.append(self.emu.advance())

    def command(self, torque: float, enable: bool = True, at_s: float | None = None) -> None:
        t = self.emu.k * 0.02 + 0.005 if at_s is None else at_s
        self.emu.on_frame(0x201, self.ctl.encode_command(torque, enable), t)

    def feedback(self):  # type: ignore[no-untyped-def]
        can_id, data = self.emu.feedback()
        return self.ctl.decode_feedback(can_id, data)


def test_lockstep_applies_the_command_over_its_own_interval() -> None:
    b = Bench(start_enabled=True)
    assert b.emu.latch == "lockstep"
    b.command(2.0)
    b.advance()
    assert b.truth[0].applied_torque == pytest.approx(2.0, abs=1e-5)
    assert b.emu.y == pytest.approx(PLANT.b * 2.0 + PLANT.d, abs=1e-6)


def test_next_sample_delays_by_exactly_one_sample() -> None:
    b = Bench(delay=1, start_enabled=True)
    assert b.emu.latch == "next_sample"
    torques = [1.0, 2.0, 3.0, 4.0]
    for u in torques:
        b.command(u)
        b.advance()
    applied = [row.applied_torque for row in b.truth]
    assert applied == pytest.approx([0.0, 1.0, 2.0, 3.0], abs=1e-5)


def test_on_receipt_integrates_the_two_pieces_exactly() -> None:
    b = Bench(latch="on_receipt", start_enabled=True)
    b.command(1.0, at_s=0.0)
    b.advance()  # 1.0 from t = 0 over the whole first interval
    y1 = b.emu.y
    b.command(3.0, at_s=0.02 + 0.008)
    b.advance()
    first = discretize(0.020, 0.080, 0.500, 0.040, 0.008)
    second = discretize(0.020, 0.080, 0.500, 0.040, 0.012)
    y_mid = first.a * y1 + first.b * 1.0 + first.d
    assert b.emu.y == pytest.approx(second.a * y_mid + second.b * 3.0 + second.d, rel=1e-9)


def test_drive_enables_on_command_and_reports_it() -> None:
    b = Bench()
    fb = b.feedback()
    assert fb is not None and not fb.enabled
    b.command(0.0, enable=True)
    b.advance()
    fb = b.feedback()
    assert fb is not None and fb.enabled and fb.input_delay_samples == 0


def test_watchdog_trips_after_three_silent_samples_and_needs_an_acknowledge() -> None:
    b = Bench(start_enabled=True)
    b.command(2.0)
    b.advance()
    for _ in range(2):
        b.advance()  # no command: the last one holds
        assert not b.emu.tripped
    assert b.truth[-1].applied_torque == pytest.approx(2.0, abs=1e-5)
    b.advance()
    assert b.emu.tripped and not b.emu.enabled
    b.advance()
    assert b.truth[-1].applied_torque == 0.0
    fb = b.feedback()
    assert fb is not None and fb.watchdog_tripped and not fb.enabled
    b.command(1.0, enable=True)  # ignored while tripped
    b.advance()
    assert b.truth[-1].applied_torque == 0.0
    b.command(0.0, enable=False)  # acknowledge
    b.advance()
    b.command(1.0, enable=True)
    b.advance()
    assert not b.emu.tripped
    assert b.truth[-1].applied_torque == pytest.approx(1.0, abs=1e-5)


def test_rejected_commands_are_counted_and_not_applied() -> None:
    b = Bench(start_enabled=True)
    data = bytearray(b.ctl.encode_command(4.0, True))
    data[0] ^= 0xFF
    b.emu.on_frame(0x201, bytes(data), 0.005)
    b.advance()
    assert b.emu.commands_rejected == 1
    assert b.truth[0].applied_torque == 0.0


def test_noise_follows_the_scenario_draw_order() -> None:
    import numpy as np

    s = load_scenario(ROOT / "config/scenarios/lesson.yaml")
    emu = DriveEmulator(s, DrivectlProfile(LAYOUTS, 1), start_enabled=True)
    rng = np.random.default_rng(s.seed)
    z = rng.standard_normal(5)
    assert emu.y_meas == 0.01 * round(0.004 * z[0] / 0.01)
    emu.advance()
    y1 = PLANT.d + 0.001 * z[1]
    assert emu.y == pytest.approx(y1, abs=1e-15)
    assert emu.y_meas == 0.01 * round((y1 + 0.004 * z[2]) / 0.01)
