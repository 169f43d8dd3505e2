from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from drivectl.codec import DrivectlProfile, DriveFeedback, Setpoint, compile_dbc
from drivectl.config import DriveConfig, load_drive_config
from drivectl.core.reference import Constant, ReferenceProfile, Segment
from drivectl.core.supervisor import State
from drivectl.protocols.base import Note, Severity
from drivectl.protocols.drivectl import DrivectlProtocol
from drivectl.service.controller import Controller, Handled, Sample
from drivectl.service.host import HostLink
from drivectl.service.reference_source import ProfileReference, SetpointReference
from drivectl.service.safety import FaultCode

ROOT = Path(__file__).resolve().parents[2]
LAYOUTS = compile_dbc((ROOT / "config/drivectl.dbc").read_text())
DRIVE = load_drive_config(ROOT / "config/drive.yaml")
# enabled and steered by Setpoint frames
SETPOINT_DRIVE = dataclasses.replace(
    DRIVE,
    service=dataclasses.replace(
        DRIVE.service,
        enable="on_setpoint",
        reference=dataclasses.replace(DRIVE.service.reference, source="can"),
    ),
)
STEP = ReferenceProfile((Segment(float("inf"), Constant(5.0)),))


class Wire:
    def __init__(
        self, drive: DriveConfig = DRIVE, setpoints: bool = False, experiment: object = None
    ) -> None:
        self.drive_side = DrivectlProfile(LAYOUTS, 1)
        ref = (
            SetpointReference(drive.service.reference)
            if setpoints
            else ProfileReference(STEP, 0.02, drive.control.input_delay_samples)
        )
        self.protocol = DrivectlProtocol(DrivectlProfile(LAYOUTS, 1))
        host = HostLink(DrivectlProfile(LAYOUTS, 1))
        self.ctl = Controller(drive, self.protocol, host, ref, experiment=experiment)  # type: ignore[arg-type]
        self.host = DrivectlProfile(LAYOUTS, 1)
        self.samples: list[Sample] = []  # what the feedback frames made, in order
        self.notes: list[Note] = []  # every note of every call, in order

    def frame(self, can_id: int, data: bytes, t: float) -> Handled:
        handled = self.ctl.on_frame(can_id, data, t)
        self.notes += handled.notes
        return handled

    def texts(self, severity: Severity | None = None) -> list[str]:
        return [n.text for n in self.notes if severity is None or n.severity is severity]

    def feed(self, y: float = 0.0, enabled: bool = True, t: float = 0.0, **flags: bool):  # type: ignore[no-untyped-def]
        fb = DriveFeedback(
            y,
            enabled,
            flags.get("fault", False),
            flags.get("watchdog", False),
            False,
            flags.get("delay", 0),
            0,
        )
        out, sample, _, _ = self.frame(0x181, self.drive_side.encode_feedback(fb), t)
        if sample is not None:
            self.samples.append(sample)
        return [self.drive_side.decode_command(i, d) for i, d in out if i == 0x201]


def test_no_torque_before_the_drive_reports_enabled() -> None:
    w = Wire()
    assert w.ctl.on_frame(0x201, b"\x00" * 8, 0.0) == ([], None, [], None)  # not ours: nothing
    (cmd,) = w.feed(enabled=False)
    assert cmd is not None and cmd.enable and cmd.torque_nm == 0.0
    assert not w.samples
    (cmd,) = w.feed(enabled=True)
    assert cmd is not None and cmd.torque_nm > 0.0
    assert len(w.samples) == 1 and w.samples[0].k == 0


def test_enable_on_setpoint_waits_for_the_request() -> None:
    w = Wire(SETPOINT_DRIVE, setpoints=True)
    (cmd,) = w.feed()
    assert cmd is not None and not cmd.enable and cmd.torque_nm == 0.0
    w.ctl.on_frame(0x301, w.host.encode_setpoint(Setpoint(3.0, True, False)), 0.01)
    (cmd,) = w.feed(t=0.02)
    assert cmd is not None and cmd.enable and cmd.torque_nm > 0.0
    assert w.samples[-1].reference == 3.0


def test_a_drive_fault_or_watchdog_is_acknowledged_with_enable_off() -> None:
    w = Wire()
    w.feed()
    (cmd,) = w.feed(watchdog=True, enabled=False)
    assert cmd is not None and not cmd.enable and cmd.torque_nm == 0.0
    assert not w.ctl.running
    assert w.ctl.safety.state is State.SAFE_STOP
    assert w.ctl.safety.fault_code is FaultCode.DRIVE
    (stop,) = [t for t in w.texts(Severity.WARNING) if "ADAPTIVE -> SAFE_STOP" in t]
    assert stop.startswith("supervisor: ADAPTIVE -> SAFE_STOP on drive_fault")
    assert stop.endswith("(drive: the drive's command watchdog expired)")


def test_status_frames_at_the_configured_rate() -> None:
    w = Wire()
    sent = []
    for k in range(50):
        fb = DriveFeedback(0.0, True, False, False, False, 0, 0)
        out = w.ctl.on_frame(0x181, w.drive_side.encode_feedback(fb), k * 0.02).frames
        sent += [i for i, _ in out]
    assert sent.count(0x201) == 50
    assert sent.count(0x281) == 10  # 10 Hz over 1 s of 50 Hz samples


def test_another_delay_announced_by_the_drive_holds_fallback() -> None:
    # rls fits a delay-blind regression to a delayed drive fast and the loop would cycle
    # in and out of FALLBACK (lesson-delay1 on drive.yaml: 1.47 rad/s RMS): no adaptation
    w = Wire()
    y, u = 0.0, 0.0
    for k in range(300):  # 6 s: three times the trust time; a motor that answers the torque
        commands = w.feed(y=y, t=0.02 * k, delay=1)
        y = 0.92 * y + 0.48 * u - 0.04
        u = commands[-1].torque_nm if commands and commands[-1] is not None else 0.0
    assert any(
        e.startswith("control.input_delay_samples is 0 but the drive announces 1")
        for e in w.texts(Severity.ERROR)
    )
    assert w.ctl.safety.state is State.FALLBACK
    assert w.ctl.safety.fault_code is FaultCode.DELAY_MISMATCH
    assert w.ctl.loop.estimator.frozen


def test_another_delay_is_only_a_warning_with_delay_mismatch_warn() -> None:
    safety = dataclasses.replace(DRIVE.service.safety, delay_mismatch="warn")
    w = Wire(dataclasses.replace(DRIVE, service=dataclasses.replace(DRIVE.service, safety=safety)))
    w.feed(delay=1)
    assert any(e.startswith("control.input_delay_samples is 0") for e in w.texts(Severity.WARNING))
    assert w.ctl.safety.state is State.ADAPTIVE


def test_a_lost_frame_drops_the_broken_regression() -> None:
    w = Wire()
    w.feed(1.0)
    w.feed(1.1)
    fb = DriveFeedback(1.2, True, False, False, False, 0, 0)
    w.drive_side.encode_feedback(fb)  # this one is lost on the way
    sample = w.ctl.on_frame(0x181, w.drive_side.encode_feedback(fb), 0.06).sample
    assert sample is not None
    assert math.isnan(sample.result.prediction_error)
    assert w.protocol.codec.feedback_lost == 1


def test_bad_frames_send_nothing_and_are_counted() -> None:
    w = Wire()
    assert w.ctl.on_frame(0x181, b"\x00" * 8, 0.0) == ([], None, [], None)
    assert w.ctl.protocol.rejected() == {"DriveFeedback.bad_crc": 1}


def test_stale_setpoint_holds_then_ramps_to_zero() -> None:
    ref = SetpointReference(DRIVE.service.reference)  # timeout 0.1, hold 0.5, ramp 20
    assert ref.at(0, 0.0) == (0.0, 0.0)
    ref.on_setpoint(Setpoint(10.0, True, False), 1.0)
    assert ref.at(0, 1.05)[0] == 10.0
    assert ref.at(0, 1.55)[0] == 10.0  # stale, held
    assert ref.at(0, 1.6 + 0.25)[0] == pytest.approx(5.0)
    assert ref.at(0, 3.0)[0] == 0.0
    ref.on_setpoint(Setpoint(-4.0, True, False), 3.0)
    assert ref.at(0, 3.6 + 0.1)[0] == pytest.approx(-2.0)


def reset_frame(w: Wire) -> bytes:
    return w.host.encode_setpoint(Setpoint(0.0, True, True))


def test_safe_stop_is_left_by_a_reset_once_the_drive_fault_is_gone() -> None:
    w = Wire()
    w.feed(t=0.0)
    w.feed(t=0.02, fault=True)
    assert w.ctl.safety.state is State.SAFE_STOP
    w.frame(0x301, reset_frame(w), 0.03)
    assert w.ctl.safety.state is State.SAFE_STOP  # the fault bit is still set
    (cmd,) = w.feed(t=0.04)  # fault gone; still latched: zero torque, enable off
    assert cmd is not None and (cmd.torque_nm, cmd.enable) == (0.0, False)
    w.frame(0x301, reset_frame(w), 0.05)
    assert w.ctl.safety.state is State.INIT
    w.feed(t=0.06)
    assert w.ctl.safety.state is State.ADAPTIVE


def test_feedback_timeout_sends_zero_torque_from_tick_and_recovers_after_reset() -> None:
    w = Wire()
    w.feed(t=0.0)
    assert w.ctl.tick(0.05) == ([], None, [], None)  # within 3 periods
    out, _, notes, _ = w.ctl.tick(0.07)
    assert len(out) == 1
    assert [n.severity for n in notes] == [Severity.WARNING]
    cmd = w.drive_side.decode_command(*out[0])
    assert cmd is not None and (cmd.torque_nm, cmd.enable) == (0.0, False)
    assert w.ctl.safety.state is State.SAFE_STOP
    assert w.ctl.tick(0.09) == ([], None, [], None)  # once
    w.ctl.reset(0.10)
    assert w.ctl.safety.state is State.SAFE_STOP  # no fresh feedback yet
    w.feed(t=0.11)
    w.ctl.reset(0.12)
    assert w.ctl.safety.state is State.INIT
    w.feed(t=0.13)
    assert w.ctl.safety.state is State.ADAPTIVE


def test_an_invalid_frame_flood_latches_fault_until_the_window_has_passed() -> None:
    w = Wire()
    w.feed(t=0.0)
    for i in range(6):
        w.ctl.on_frame(0x181, b"\x00" * 8, 0.02 * (i + 1))
    assert w.ctl.safety.state is State.FAULT
    w.feed(t=0.2)
    w.ctl.reset(0.3)
    assert w.ctl.safety.state is State.FAULT  # six in the last second: the cause is not gone
    w.ctl.reset(1.5)
    assert w.ctl.safety.state is State.INIT


def test_bursts_of_lost_frames_are_no_invalid_frame_flood() -> None:
    # a loaded host whose socket queue overflows: the frames that are read are on time, but
    # four of every five never arrive, so each counter step (5) is beyond max_counter_delta
    w = Wire()
    w.feed(t=0.0)
    fb = DriveFeedback(0.0, True, False, False, False, 0, 0)
    for i in range(20):
        for _ in range(4):
            w.drive_side.encode_feedback(fb)  # lost in the overflowing queue
        w.feed(t=0.02 * (i + 1))
    assert w.protocol.codec.feedback_stream.jumps == 20
    assert w.protocol.codec.feedback_lost == 80
    assert w.ctl.protocol.rejected() == {}
    # more than 5 in 1 s would have been FAULT (the speed held at 0 under a 5 rad/s step
    # is the tracking monitor's: FALLBACK)
    assert w.ctl.safety.state is not State.FAULT
    assert all(math.isnan(s.result.prediction_error) for s in w.samples[1:])  # no regression
    # across a gap; frames that are wrong are still the flood
    for i in range(6):
        w.ctl.on_frame(0x181, b"\x00" * 8, 0.5 + 0.02 * i)
    assert w.ctl.safety.state is State.FAULT


def test_withdrawn_enable_ramps_to_a_stop() -> None:
    w = Wire(SETPOINT_DRIVE, setpoints=True)
    w.ctl.on_frame(0x301, w.host.encode_setpoint(Setpoint(5.0, True, False)), 0.0)
    w.feed(3.0, t=0.01)
    assert w.ctl.safety.state is State.ADAPTIVE
    w.ctl.on_frame(0x301, w.host.encode_setpoint(Setpoint(5.0, False, False)), 0.02)
    w.feed(3.0, t=0.03)
    assert w.ctl.safety.state is State.STOPPING
    y = 3.0
    for k in range(400):
        w.feed(y, t=0.04 + 0.02 * k)
        y *= 0.97  # the motor slows down
        if w.ctl.safety.state is State.SAFE_STOP:
            break
    assert w.ctl.safety.state is State.SAFE_STOP
    assert w.ctl.safety.fault_code is FaultCode.STOP_REQUESTED


def test_drivectl_reset_reaches_the_daemon_over_the_bus(tmp_path: Path) -> None:
    import threading

    from drivectl.cli import main
    from drivectl.transport import Transport, unique_virtual_channel

    channel = unique_virtual_channel("reset-test")
    text = (
        (ROOT / "config/drive.yaml")
        .read_text()
        .replace(
            "  interface: socketcan\n  channel: vcan0",
            f"  interface: virtual\n  channel: {channel}",
        )
    )
    text = text.replace("dbc: drivectl.dbc", f"dbc: {ROOT / 'config/drivectl.dbc'}")
    cfg = tmp_path / "drive.yaml"
    cfg.write_text(text)
    w = Wire()
    w.feed(t=0.0)
    w.feed(t=0.02, fault=True)
    w.feed(t=0.04)  # the fault bit is gone; SAFE_STOP is latched
    assert w.ctl.safety.state is State.SAFE_STOP
    with Transport.virtual(channel, [0x301]) as bus:
        sender = threading.Thread(target=main, args=(["reset", "--config", str(cfg)],))
        sender.start()
        frames = []
        while len(frames) < 3 and (f := bus.recv(60.0)) is not None:  # (a bound on a hang)
            frames.append(f)
        sender.join(60.0)
    for f in frames:
        w.ctl.on_frame(f.can_id, f.data, 0.05)
    assert w.ctl.safety.state is State.INIT


def test_notes_carry_their_severity() -> None:
    w = Wire()
    w.feed(t=0.0)
    w.feed(t=0.02, fault=True)
    assert (Severity.INFO, "drive enabled: adaptive loop running") in w.notes
    fault = "drive drivectl node 1: the drive reports a fault (code 0x1)"
    assert (Severity.WARNING, fault) in w.notes
    supervisor = [n.severity for n in w.notes if n.text.startswith("supervisor:")]
    assert supervisor == [Severity.INFO, Severity.WARNING]  # INIT -> ADAPTIVE -> SAFE_STOP


def test_a_drive_sending_at_another_rate_than_sample_time_is_said_once() -> None:
    w = Wire()
    t = 0.0
    for _ in range(120):  # 23 ms apart for 2.8 s, sample_time 20 ms: 15 % off
        w.feed(t=t)
        t += 0.023
    (warning,) = [n for n in w.texts(Severity.WARNING) if "feedback frames" in n]
    assert warning.startswith("feedback frames come every 23 ms over the last second, but ")
    for _ in range(120):  # then at 20.4 ms: within 10 %
        w.feed(t=t)
        t += 0.0204
    assert [n for n in w.texts(Severity.INFO) if "feedback frames" in n] == [
        "feedback frames every 20.4 ms again"
    ]


class Scripted:
    """An experiment of its own (the seam's second implementation): a fixed command per k,
    finished after ``until``; it keeps what the controller says went out."""

    def __init__(self, commands: dict[int, float], until: int = 10_000) -> None:
        self.commands = commands
        self.until = until
        self.record: list[tuple[int, float, State]] = []
        self.delay: int | None = None  # what the drive announced

    @property
    def finished(self) -> bool:
        return bool(self.record) and self.record[-1][0] + 1 >= self.until

    def command(self, k: int, y: float) -> float:
        return self.commands.get(k, 0.25)

    def sent(self, k: int, y: float, u: float, state: State, lost: int) -> None:
        self.record.append((k, u, state))

    def announced(self, input_delay_samples: int) -> None:
        self.delay = input_delay_samples


def test_an_experiment_chooses_the_command_while_the_axis_runs() -> None:
    exp = Scripted({1: 1.5, 2: -7.0})
    w = Wire(experiment=exp)
    torques = [w.feed(1.0, t=0.02 * i)[0].torque_nm for i in range(4)]
    # not the law's command (which would push towards 5 rad/s): the experiment's, within
    # the torque limit (5)
    assert torques == pytest.approx([0.25, 1.5, -5.0, 0.25], abs=1e-6)
    assert [(k, s) for k, _, s in exp.record] == [(k, State.ADAPTIVE) for k in range(4)]
    assert [u for _, u, _ in exp.record] == pytest.approx(torques, abs=1e-6)
    # the loop and the supervisor know what went out (the regressor, a later stop ramp)
    assert w.ctl.loop.last_command == pytest.approx(0.25)


def test_an_experiment_hears_the_delay_the_drive_announces() -> None:
    exp = Scripted({})
    w = Wire(experiment=exp)
    w.feed(1.0, t=0.0, delay=2)
    assert exp.delay == 2


def test_an_experiments_command_obeys_the_rate_limit() -> None:
    rated = dataclasses.replace(
        DRIVE, control=dataclasses.replace(DRIVE.control, torque_rate_limit_per_s=10.0)
    )
    w = Wire(rated, experiment=Scripted({k: 4.0 for k in range(5)}))
    torques = [w.feed(1.0, t=0.02 * i)[0].torque_nm for i in range(4)]
    assert torques == pytest.approx([0.2, 0.4, 0.6, 0.8], abs=1e-6)  # 10/s x 20 ms per sample


def test_every_stop_path_stays_the_supervisors_under_an_experiment() -> None:
    w = Wire(experiment=Scripted({}, until=10_000))
    w.feed(1.0, t=0.0)
    (cmd,) = w.feed(1.0, t=0.02, fault=True)  # the drive's fault: SAFE_STOP, zero torque
    assert w.ctl.safety.state is State.SAFE_STOP
    assert (cmd.torque_nm, cmd.enable) == (0.0, False)
    fast = Wire(experiment=Scripted({}))
    fast.feed(1.0, t=0.0)
    fast.feed(105.0, t=0.02)  # over max_speed (100): the stop ramp, not the experiment
    assert fast.ctl.safety.state is State.STOPPING
    ramp = [fast.feed(105.0, t=0.04 + 0.02 * i)[0].torque_nm for i in range(10)]
    # the ramp's PI brakes more and more (the motor keeps its speed here); the experiment
    # asked for +0.25 every sample
    assert ramp[0] < 0.25 and ramp[-1] < 0.0 and ramp == sorted(ramp, reverse=True)
    late = Wire(experiment=Scripted({}))
    late.feed(1.0, t=0.0)
    out, _, _, _ = late.ctl.tick(0.1)  # feedback timeout: zero torque from tick
    assert late.ctl.safety.state is State.SAFE_STOP
    assert late.drive_side.decode_command(*out[0]).torque_nm == 0.0


def test_a_finished_experiment_stops_the_axis_by_its_ramp() -> None:
    exp = Scripted({}, until=3)
    w = Wire(experiment=exp)
    for i in range(3):
        w.feed(2.0, t=0.02 * i)
    assert exp.finished and w.ctl.safety.state is State.ADAPTIVE
    w.feed(2.0, t=0.06)
    assert w.ctl.safety.state is State.STOPPING
    y = 2.0
    for k in range(200):
        w.feed(y, t=0.08 + 0.02 * k)
        y *= 0.9
        if w.ctl.safety.state is State.SAFE_STOP:
            break
    assert w.ctl.safety.state is State.SAFE_STOP
    assert w.ctl.safety.fault_code is FaultCode.STOP_REQUESTED
