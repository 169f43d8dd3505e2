"""The CiA 402 per-sample path: drivectl's own (the transport's recv, the protocol's
compiled PDO codec) against canopen's (its Notifier thread, its PdoMap decode and encode),
measured in one run on this machine; and the bring-up's time over SDO.

    .venv/bin/python tools/bench_cia402.py

Prints, for the TPDO in (statusword + velocity actual) and the RPDO out (controlword +
target torque): the cost per frame of each codec, and the time from a frame's send on a
python-can virtual bus to the code that handles it (recv in the loop's thread, or
canopen's callback in its Notifier thread), median and 99th percentile over the frames.
"""

from __future__ import annotations

import statistics
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import canopen

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from drivectl.build import compiled_dbc  # noqa: E402
from drivectl.config import load_scenario  # noqa: E402
from drivectl.emulator.cia402 import Cia402Emulator  # noqa: E402
from drivectl.protocols.cia402 import Cia402  # noqa: E402
from drivectl.protocols.cia402_wire import Cia402Wire  # noqa: E402
from drivectl.service.bring_up import BringUp  # noqa: E402
from drivectl.transport import Transport, unique_virtual_channel  # noqa: E402

LAYOUTS = compiled_dbc((ROOT / "config/cia402.dbc").read_text())
EDS = str(ROOT / "config/cia402-drive.eds")
WIRE = Cia402Wire(dbc=ROOT / "config/cia402.dbc")
TS = 0.02
TPDO = bytes.fromhex("3702a0860100")  # OPERATION ENABLED, 100000 units
N_CODEC = 100_000
N_LATENCY = 2_000


def per_call_us(call: Callable[[], object], n: int) -> float:
    t0 = time.perf_counter()
    for _ in range(n):
        call()
    return (time.perf_counter() - t0) / n * 1e6


def mapped(pdo: Any, *indices: int) -> Any:
    """A canopen PdoMap mapped to ``indices`` (in memory, as the bring-up maps the drive)."""
    pdo.clear()
    for index in indices:
        pdo.add_variable(index)
    return pdo


def ours_codec() -> tuple[float, float]:
    protocol = Cia402(LAYOUTS, WIRE, TS)
    drive = Cia402Emulator(
        load_scenario(ROOT / "config/scenarios/lesson-delay1.yaml"), LAYOUTS, WIRE
    )
    from drivectl.service.bring_up import run_in_memory

    run_in_memory(protocol, drive.serve)
    protocol.cycle(0.0)
    on_frame = protocol.on_frame
    decode = per_call_us(lambda: on_frame(0x181, TPDO, 0.0), N_CODEC)
    torque = protocol.torque
    encode = per_call_us(lambda: torque(0.123), N_CODEC)
    return decode, encode


def canopen_codec() -> tuple[float, float]:
    network = canopen.Network()  # no bus: the PDO maps decode and encode in memory
    node = canopen.RemoteNode(1, EDS)
    network.add_node(node)
    tpdo = mapped(node.tpdo[1], 0x6041, 0x606C)
    rpdo = mapped(node.rpdo[1], 0x6040, 0x6071)
    status, velocity = tpdo.map[0], tpdo.map[1]
    controlword, torque = rpdo.map[0], rpdo.map[1]

    def decode() -> tuple[int, int]:
        tpdo.on_message(0x181, TPDO, 0.0)
        return status.raw, velocity.raw

    def encode() -> bytes:
        controlword.raw = 0x0F
        torque.raw = 123
        return bytes(rpdo.data)

    return per_call_us(decode, N_CODEC), per_call_us(encode, N_CODEC)


def latencies(receive_in_notifier: bool) -> list[float]:
    """Send -> handler, us, for N_LATENCY frames a millisecond apart."""
    channel = unique_virtual_channel("bench-cia402")
    sender = Transport.virtual(channel, [])
    got: list[float] = []
    done = threading.Event()
    if receive_in_notifier:
        network = canopen.Network()
        network.connect(interface="virtual", channel=channel)
        node = canopen.RemoteNode(1, EDS)
        network.add_node(node)
        tpdo = mapped(node.tpdo[1], 0x6041, 0x606C)
        tpdo.cob_id = 0x181
        tpdo.enabled = True
        tpdo.subscribe()

        def on_tpdo(_: object) -> None:
            got.append(time.perf_counter())
            if len(got) == N_LATENCY:
                done.set()

        tpdo.add_callback(on_tpdo)
        stop = network.disconnect
    else:
        receiver = Transport.virtual(channel, [0x181])

        def loop() -> None:
            while len(got) < N_LATENCY:
                frame = receiver.recv(0.1)
                if frame is not None:
                    got.append(time.perf_counter())
            done.set()

        threading.Thread(target=loop, daemon=True).start()
        stop = receiver.close
    sent = []
    for _ in range(N_LATENCY):
        sent.append(time.perf_counter())
        sender.send(0x181, TPDO)
        time.sleep(0.001)
    done.wait(10.0)
    stop()
    sender.close()
    return [(g - s) * 1e6 for s, g in zip(sent, got, strict=False)]


def bring_up_ms() -> float:
    channel = unique_virtual_channel("bench-bringup")
    bus = {"interface": "virtual", "channel": channel}
    drive = Cia402Emulator(
        load_scenario(ROOT / "config/scenarios/lesson-delay1.yaml"), LAYOUTS, WIRE
    )
    protocol = Cia402(LAYOUTS, WIRE, TS)
    with BringUp(bus, [protocol]) as bring_up:
        drive.attach(bus)
        t0 = time.perf_counter()
        bring_up.run(protocol)
        elapsed = (time.perf_counter() - t0) * 1e3
        drive.detach()
    return elapsed


def p99(values: list[float]) -> float:
    return statistics.quantiles(values, n=100)[98]


def main() -> None:
    import drivectl

    print(f"drivectl {drivectl.build_kind()}, python-can virtual bus, one process")
    ours_in, ours_out = ours_codec()
    theirs_in, theirs_out = canopen_codec()
    print(
        f"TPDO decode: drivectl {ours_in:.2f} us, canopen PdoMap {theirs_in:.2f} us "
        f"({theirs_in / ours_in:.1f} x)"
    )
    print(
        f"RPDO encode: drivectl {ours_out:.2f} us, canopen PdoMap {theirs_out:.2f} us "
        f"({theirs_out / ours_out:.1f} x)"
    )
    for name, notifier in (("drivectl recv()", False), ("canopen Notifier", True)):
        lat = latencies(notifier)
        print(
            f"send -> handler, {name}: p50 {statistics.median(lat):.0f} us, "
            f"p99 {p99(lat):.0f} us, max {max(lat):.0f} us ({len(lat)} frames)"
        )
    runs = [bring_up_ms() for _ in range(5)]
    print(
        "bring-up (27 SDO/NMT steps, drive already booted): "
        f"median {statistics.median(runs):.0f} ms"
    )


if __name__ == "__main__":
    main()
