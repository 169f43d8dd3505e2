"""Configs with several axes: each a full axis under one bus; ids unique across axes; the
bus budget at the configured bitrate (CAN FD's data phase too); every bad input one line."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import pytest
import yaml

from drivectl.build import expected_load, make_links
from drivectl.cli import main
from drivectl.config import load_config, load_drive_config
from drivectl.errors import ConfigError
from drivectl.service.daemon import Daemon

ROOT = Path(__file__).resolve().parents[1]
DBC = str(ROOT / "config/drivectl.dbc")
TWO_AXES: dict[str, Any] = yaml.safe_load((ROOT / "config/two-axes.yaml").read_text())


def drivectl_axis(name: str, node_id: int, sample_time_s: float = 0.02) -> dict[str, Any]:
    axis = copy.deepcopy(TWO_AXES["axes"][0])
    axis.update(name=name, sample_time=sample_time_s)
    axis["wire"] = {"profile": "drivectl", "dbc": DBC, "node_id": node_id}
    return axis


def odrive_axis(name: str, node_id: int, host_node: int | None = None) -> dict[str, Any]:
    axis = copy.deepcopy(TWO_AXES["axes"][0])
    axis.update(name=name, sample_time=0.01)
    axis["wire"] = {"profile": "odrive", "firmware": "0.6", "node_id": node_id}
    axis["wire"]["dbc"] = str(ROOT / "config/odrive-cansimple-0.6.dbc")
    axis["host"] = {"dbc": DBC} if host_node is None else {"dbc": DBC, "node_id": host_node}
    return axis


def write(tmp_path: Path, axes: list[dict[str, Any]], **can: Any) -> Path:
    doc = {"can": {"interface": "virtual", "channel": "axes-config", **can}, "axes": axes}
    path = tmp_path / "axes.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def check(path: Path, capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(["check", "--config", str(path)])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_the_shipped_two_axis_configs_load() -> None:
    two = load_config(ROOT / "config/two-axes.yaml")
    assert [(d.name, d.service.wire.node_id, d.service.host.node_id) for d in two.axes] == [
        ("x", 1, 1),
        ("y", 2, 2),
    ]
    assert two.bus.can == {"interface": "socketcan", "channel": "vcan0"}  # max_load out
    assert two.bus.max_bus_load == 0.8
    assert all(d.service.can == two.bus.can for d in two.axes)
    odrives = load_config(ROOT / "config/odrive-two-axes.yaml")
    assert [(d.service.wire.profile, d.service.wire.node_id) for d in odrives.axes] == [
        ("odrive", 0),
        ("odrive", 1),
    ]
    assert [d.service.host.node_id for d in odrives.axes] == [1, 2]


def test_a_single_axis_file_is_one_axis_named_axis_unless_it_says() -> None:
    one = load_config(ROOT / "config/drive.yaml")
    assert [d.name for d in one.axes] == ["axis"]
    assert one.axes[0] == load_drive_config(ROOT / "config/drive.yaml")


def test_a_single_axis_command_refuses_a_file_of_several(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as err:
        load_drive_config(ROOT / "config/two-axes.yaml")
    assert str(err.value).endswith("axes: expected a single-axis config here, got 2 (x, y)")


def test_axes_may_mix_protocols_and_sample_times(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write(tmp_path, [drivectl_axis("arm", 1), odrive_axis("wheel", 0)])
    code, out, _ = check(path, capsys)
    assert code == 0
    assert "axis arm: drivectl node 1, sample_time 0.02 s" in out
    assert "axis wheel: odrive node 0, sample_time 0.01 s" in out
    # the ODrive axis's host messages default to node 2 (its place + 1), not the arm's 1
    assert [d.service.host.node_id for d in load_config(path).axes] == [1, 2]


@pytest.mark.parametrize(
    ("axes", "message"),
    [
        (
            [drivectl_axis("x", 1), drivectl_axis("y", 1)],
            "axes[1].wire.node_id: expected CAN ids no other axis uses, got 0x181 used by "
            "axis x (drivectl node 1) and axis y (drivectl node 1)",
        ),
        (
            # ODrive node 12 is 0x180-0x19F: drivectl node 1's DriveFeedback is 0x181
            [drivectl_axis("x", 1), odrive_axis("w", 12)],
            "axes[1].wire.node_id: expected CAN ids no other axis uses, got 0x181 used by "
            "axis x (drivectl node 1) and axis w (odrive node 12)",
        ),
        (
            [drivectl_axis("x", 1), odrive_axis("w", 0, host_node=1)],
            "axes[1].host.node_id: expected CAN ids no other axis uses, got 0x281 used by "
            "axis x (host node 1) and axis w (host node 1)",
        ),
    ],
)
def test_two_axes_on_one_can_id_are_one_line_naming_both(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], axes: list[dict[str, Any]], message: str
) -> None:
    code, _, err = check(write(tmp_path, axes), capsys)
    assert (code, err) == (2, f"{tmp_path / 'axes.yaml'}: {message}\n")


def eight_at_1_khz() -> list[dict[str, Any]]:
    return [drivectl_axis(f"j{i}", i, 0.001) for i in range(1, 9)]


def test_eight_axes_at_1_khz_do_not_fit_a_classic_1_mbit_bus(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write(tmp_path, eight_at_1_khz(), bitrate=1_000_000)
    code, _, err = check(path, capsys)
    assert code == 2 and len(err.splitlines()) == 1
    # 16 frames of 135 bits a ms, and 8 status frames at 10 Hz: 217.1 %
    assert (
        "can.max_load: expected a bus load of at most 80% at 1000000 bit/s, got 217.1 % of the "
        "bus; " in err
    )
    assert "largest: j1: node 1: DriveFeedback 13.5 %" in err
    # the daemon refuses it too, before it opens the bus
    with pytest.raises(ConfigError, match=r"can\.max_load: expected a bus load of at most 80%"):
        Daemon(load_config(path))


def test_on_can_fd_the_data_phase_bitrate_counts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write(tmp_path, eight_at_1_khz(), bitrate=1_000_000, fd=True, data_bitrate=8_000_000)
    code, out, _ = check(path, capsys)
    # 8 bytes: 34 bits at 1 Mbit/s and 113 at 8 Mbit/s, 48.1 us a frame: 16 a ms are 77.0 %,
    # with the status frames (8 axes x 10 Hz) 77.4 %
    assert code == 0
    assert "at 1000000 bit/s, CAN FD data phase 8000000 bit/s: 77.4 % of the bus" in out
    machine = load_config(path)
    assert expected_load(machine, make_links(machine)).share == pytest.approx(
        (16_000 + 80) * (34e-6 + 113 / 8e6)
    )


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"max_load": 1.5}, "can.max_load: expected a number in (0, 1], got 1.5"),
        ({"bitrate": "fast"}, "can.bitrate: expected an integer >= 1, got the string 'fast'"),
    ],
)
def test_bad_bus_keys_are_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], change: dict[str, Any], message: str
) -> None:
    code, _, err = check(write(tmp_path, [drivectl_axis("x", 1)], **change), capsys)
    assert (code, err) == (2, f"{tmp_path / 'axes.yaml'}: {message}\n")


def test_bad_axes_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write(tmp_path, [drivectl_axis("x", 1), drivectl_axis("x", 2)])
    code, _, err = check(path, capsys)
    assert (code, err) == (2, f"{path}: axes[1].name: expected a name no other axis has, got 'x'\n")
    inner = drivectl_axis("x", 1)
    inner["can_log"] = "axis.log"  # a key of the bus, not of an axis
    code, _, err = check(write(tmp_path, [inner]), capsys)
    assert code == 2 and "axes[0].can_log: expected one of sample_time, " in err
    assert "got unknown key 'can_log'" in err
    bad = drivectl_axis("x y", 1)
    code, _, err = check(write(tmp_path, [bad]), capsys)
    assert code == 2
    assert (
        "axes[0].name: expected a name of letters, digits, _ and - (at most 32), got 'x y'" in err
    )


def test_wire_options_of_the_command_line_take_one_axis(capsys: pytest.CaptureFixture[str]) -> None:
    args = ["sim", str(ROOT / "config/scenarios/axes/two-axes.yaml")]
    args += ["--config", str(ROOT / "config/two-axes.yaml"), "--node-id", "3"]
    assert main(args) == 2
    assert capsys.readouterr().err == (
        f"{ROOT / 'config/two-axes.yaml'}: axes: expected one axis for --profile, --firmware or "
        "--node-id (set each axis's wire: instead), got 2 axes\n"
    )
