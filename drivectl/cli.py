"""The ``drivectl`` command line: thin; it parses, calls and prints."""

from __future__ import annotations

import argparse
import dataclasses
import json
import signal
import sys
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from drivectl import __version__
from drivectl.errors import DrivectlError, TransportError
from drivectl.protocols.registry import PROTOCOLS

if TYPE_CHECKING:
    from drivectl.config import DriveConfig

EXIT_USAGE = 2


def _progress_bar(k: int, n: int) -> None:
    width = 40
    filled = width * k // max(n, 1)
    sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {k}/{n} samples")
    if k >= n:
        sys.stderr.write("\n")
    sys.stderr.flush()


def cmd_sim(args: argparse.Namespace) -> int:
    from drivectl.config import bounds_note, load_drive_config, load_scenario
    from drivectl.output import format_summary, samples_path, write_outputs
    from drivectl.sim import check_compatible, simulate

    scenario = load_scenario(args.scenario)
    drive = _with_wire(load_drive_config(args.config), args.profile, args.firmware, args.node_id)
    check_compatible(scenario, drive)  # (a bad input is one line, before any note)
    note = bounds_note(drive)
    if note is not None:
        print(note, file=sys.stderr)
    show_progress = sys.stderr.isatty() and scenario.samples >= 50_000
    result = simulate(
        scenario,
        drive,
        seed=args.seed,
        progress=_progress_bar if show_progress else None,
        keep="plot",  # the summary over every sample, memory bounded whatever the length
        csv_path=samples_path(Path(args.out)) if args.out else None,
    )
    written = write_outputs(result, Path(args.out)) if args.out else []
    if args.json:
        print(json.dumps(result.summary))
    else:
        print(format_summary(result.summary))
        for path in written:
            print(f"wrote {path}")
    return 0


def _with_service(drive: DriveConfig, **changes: Any) -> DriveConfig:
    return dataclasses.replace(drive, service=dataclasses.replace(drive.service, **changes))


# bench mode's drive and daemon share one interpreter: a thread may wait for the other
# longer than the 3 ms of a 3-period command watchdog at 1 kHz (measured: trips within 30 s
# at 5 and 10 ms, none at 20 ms); a drive of its own (drivectl emulate) keeps 3 periods
BENCH_WATCHDOG_S = 0.02


def cmd_run(args: argparse.Namespace) -> int:
    from drivectl.config import load_drive_config, load_scenario
    from drivectl.logs import setup_logging
    from drivectl.service.daemon import run_daemon

    setup_logging()
    drive = load_drive_config(args.config)
    if args.telemetry:
        drive = _with_service(drive, telemetry=Path(args.telemetry))
    if args.can_log:
        drive = _with_service(drive, can_log=Path(args.can_log))
    if not args.emulate:
        return run_daemon(drive, args.duration)
    # bench mode: the emulator in a thread on a private virtual bus
    from drivectl.build import make_emulator
    from drivectl.emulator.runner import run_emulator
    from drivectl.sim import check_compatible
    from drivectl.transport import Transport, unique_virtual_channel

    scenario = load_scenario(args.emulate)
    check_compatible(scenario, drive)
    # two threads share the interpreter: by default one may hold it 5 ms at a time, longer
    # than the drive's command watchdog (3 periods) at 1 kHz; hand it over within 1/20 period
    sys.setswitchinterval(min(sys.getswitchinterval(), drive.sample_time_s / 20.0))
    channel = unique_virtual_channel("drivectl-bench")
    drive = _with_service(drive, can={"interface": "virtual", "channel": channel})
    emulator = make_emulator(
        scenario,
        drive,
        start_enabled=False,
        watchdog_samples=max(3, round(BENCH_WATCHDOG_S / drive.sample_time_s)),
    )
    stop = threading.Event()
    with Transport.virtual(channel, list(emulator.receive_ids)) as bus:
        thread = threading.Thread(
            target=run_emulator,
            args=(scenario, bus, emulator),
            kwargs={"stop": stop, "duration_s": args.duration},
            daemon=True,
        )
        thread.start()
        try:
            return run_daemon(drive, args.duration)
        finally:
            stop.set()
            thread.join(2.0)


def _with_wire(
    drive: DriveConfig, profile: str | None, firmware: str | None, node_id: int | None
) -> DriveConfig:
    """The config's wire with the command line's --profile, --firmware and --node-id."""
    from drivectl.config.schema import Node
    from drivectl.protocols.registry import protocol_module

    wire = drive.service.wire
    if profile is None and firmware is None and node_id is None:
        return drive
    keys: dict[str, object] = {"profile": profile or wire.profile}
    if keys["profile"] == wire.profile:
        keys.update({"node_id": wire.node_id, "dbc": str(wire.dbc)})
        if hasattr(wire, "firmware"):
            keys["firmware"] = wire.firmware
    if firmware is not None:
        keys["firmware"] = firmware
        keys.pop("dbc", None)  # the generation's own DBC
    if node_id is not None:
        keys["node_id"] = node_id
    node = Node("the command line", "wire", keys)
    base = Path(drive.source).resolve().parent
    new = protocol_module(str(keys["profile"])).parse_wire(node, base)
    return dataclasses.replace(drive, service=dataclasses.replace(drive.service, wire=new))


def cmd_emulate(args: argparse.Namespace) -> int:
    from drivectl.build import make_emulator
    from drivectl.config import load_drive_config, load_scenario
    from drivectl.emulator.runner import run_emulator
    from drivectl.logs import setup_logging
    from drivectl.transport import Transport

    setup_logging()
    scenario = load_scenario(args.scenario)
    drive = _with_wire(load_drive_config(args.config), args.profile, args.firmware, args.node_id)
    bus = dict(drive.service.can)
    if args.can_interface:
        bus["interface"] = args.can_interface
    if args.can_channel:
        bus["channel"] = args.can_channel
    options: dict[str, object] = {
        "latch": args.latch,
        "watchdog_samples": max(1, round(args.watchdog_timeout / scenario.sample_time_s)),
        "start_enabled": args.start_enabled,
    }
    if args.watchdog_feed is not None:
        options["watchdog_feed"] = args.watchdog_feed
    emulator = make_emulator(scenario, drive, **options)
    stop = threading.Event()

    def on_signal(signum: int, frame: object) -> None:
        stop.set()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    with Transport.open(bus, list(emulator.receive_ids)) as transport:
        run_emulator(
            scenario,
            transport,
            emulator,
            truth_path=Path(args.truth) if args.truth else None,
            duration_s=args.duration,
            forever=args.forever,
            stop=stop,
        )
    return 0


def cmd_reset(args: argparse.Namespace) -> int:
    """Send fault-reset requests (Setpoint frames with FaultReset) on the daemon's bus."""
    import time

    from drivectl.build import drivectl_codec
    from drivectl.codec import Setpoint
    from drivectl.config import load_drive_config
    from drivectl.transport import Transport

    drive = load_drive_config(args.config)
    host = drive.service.host
    profile = drivectl_codec(host.dbc, host.node_id, "host.dbc", drive.source)
    with Transport.open(drive.service.can, []) as bus:
        # a new sender: the daemon may reject the first frame as a counter jump, then resyncs
        for _ in range(3):
            data = profile.encode_setpoint(Setpoint(args.velocity, args.enable, True))
            if not bus.send(profile.setpoint_id, data, time.monotonic() + 0.1):
                print(f"drivectl: reset: send failed: {bus.last_send_error}", file=sys.stderr)
                return 1
            time.sleep(drive.sample_time_s)
    print(f"sent fault-reset requests to node {profile.node_id} (0x{profile.setpoint_id:03X})")
    return 0


DEFAULT_BITRATE_BPS = 500_000  # when can.bitrate is not set (socketcan takes it from ip link)
MAX_BUS_LOAD = 0.8


def cmd_check(args: argparse.Namespace) -> int:
    """Validate a drive config without opening the bus: its files, ids and bus load."""
    from drivectl.build import make_link
    from drivectl.bus_budget import PeriodicFrame, bus_load, describe
    from drivectl.config import load_drive_config

    drive = load_drive_config(args.config)
    protocol, host = make_link(drive)  # reads the DBCs, checks the ids
    svc = drive.service
    status = PeriodicFrame(f"ControllerStatus 0x{host.status_id:03X}", 8, svc.status_rate_hz)
    bitrate = svc.can.get("bitrate")
    load = bus_load((*protocol.periodic(), status), float(bitrate or DEFAULT_BITRATE_BPS))
    rate = f"{bitrate} bit/s" if bitrate else f"{DEFAULT_BITRATE_BPS} bit/s (can.bitrate not set)"
    print(
        f"{drive.source}: {protocol.name} node {protocol.node_id}, sample_time "
        f"{drive.sample_time_s:g} s: bus load {describe(load)} at {rate}"
    )
    if load.share > MAX_BUS_LOAD:
        print(
            f"{drive.source}: can: expected a bus load of at most {MAX_BUS_LOAD:.0%}, "
            f"got {describe(load)}",
            file=sys.stderr,
        )
        return EXIT_USAGE
    return 0


def _wire_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--profile",
        choices=tuple(PROTOCOLS),
        help="the protocol the drive speaks (default: the config's wire.profile)",
    )
    parser.add_argument("--firmware", choices=("0.6", "0.5"), help="odrive: firmware generation")
    parser.add_argument("--node-id", type=int, help="the drive's node id (default: the config's)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="drivectl", description="Adaptive velocity loop for a motor drive over CAN."
    )
    parser.add_argument("--version", action="version", version=f"drivectl {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    sim = sub.add_parser("sim", help="run a scenario against the emulated motor in simulated time")
    sim.add_argument("scenario", help="scenario YAML file")
    sim.add_argument(
        "--config", default="config/drive.yaml", help="drive config (default: %(default)s)"
    )
    sim.add_argument("--out", help="directory for samples.csv, summary.json and plots")
    sim.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    sim.add_argument("--seed", type=int, help="override the scenario's seed")
    _wire_arguments(sim)
    sim.set_defaults(func=cmd_sim)

    run = sub.add_parser("run", help="the control daemon: close the loop over CAN")
    run.add_argument(
        "--config", default="config/drive.yaml", help="drive config (default: %(default)s)"
    )
    run.add_argument("--duration", type=float, help="stop after this many seconds")
    run.add_argument("--telemetry", help="telemetry CSV (overrides the config's telemetry)")
    run.add_argument("--can-log", help="CAN log: .log (candump), .asc or .blf")
    run.add_argument(
        "--emulate",
        metavar="SCENARIO",
        help="bench mode: run the emulated drive in a thread on a private virtual bus",
    )
    run.set_defaults(func=cmd_run)

    rst = sub.add_parser("reset", help="ask the daemon to leave SAFE_STOP or FAULT (cause gone)")
    rst.add_argument(
        "--config", default="config/drive.yaml", help="drive config (default: %(default)s)"
    )
    rst.add_argument(
        "--velocity", type=float, default=0.0, help="the setpoint sent with it (rad/s)"
    )
    rst.add_argument("--enable", action="store_true", help="request enable in the same frames")
    rst.set_defaults(func=cmd_reset)

    chk = sub.add_parser("check", help="validate a drive config (files, ids, bus load), no bus")
    chk.add_argument("--config", default="config/drive.yaml", help="drive config")
    chk.set_defaults(func=cmd_check)

    emu = sub.add_parser("emulate", help="play the drive and motor of a scenario on a CAN bus")
    emu.add_argument("scenario", help="scenario YAML file")
    emu.add_argument(
        "--config", default="config/drive.yaml", help="drive config for can: and wire:"
    )
    emu.add_argument("--can-interface", help="python-can interface (overrides the config)")
    emu.add_argument("--can-channel", help="CAN channel (overrides the config)")
    emu.add_argument(
        "--latch",
        choices=("lockstep", "next_sample", "on_receipt"),
        help="command latching (default from plant.input_delay_samples)",
    )
    _wire_arguments(emu)
    emu.add_argument("--watchdog-timeout", type=float, default=0.06, help="s (default %(default)s)")
    emu.add_argument(
        "--watchdog-feed",
        choices=("any", "setpoints"),
        help="odrive: which frames feed its watchdog (default: any, as firmware 0.5 does)",
    )
    emu.add_argument("--start-enabled", action="store_true", help="the drive starts enabled")
    emu.add_argument("--truth", help="write the ground truth CSV here")
    emu.add_argument("--duration", type=float, help="s (default: the scenario's duration)")
    emu.add_argument("--forever", action="store_true", help="run until stopped (a bench)")
    emu.set_defaults(func=cmd_emulate)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        code: int = args.func(args)
    except TransportError as exc:
        print(f"drivectl: {exc}", file=sys.stderr)
        return 1
    except DrivectlError as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        return 130
    return code


if __name__ == "__main__":
    sys.exit(main())
