"""The simulator's plots (needs the optional extra ``plot``: matplotlib)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

# Agg draws a long jagged line (a long run's velocity, even decimated) in one piece by
# default, in memory that grows with how much of the plot it covers: drawn in pieces of
# 1000 vertices a 14,000-point hour at 1 kHz peaks at 102 MB instead of 259 MB
matplotlib.rcParams["agg.path.chunksize"] = 1000


def _figure(title: str) -> tuple[Any, Any]:
    fig, ax = plt.subplots(figsize=(10, 4.2), dpi=100)
    ax.set_title(title)
    ax.set_xlabel("time [s]")
    ax.grid(True, alpha=0.3)
    return fig, ax


STATE_NAMES = ("INIT", "ADAPTIVE", "FALLBACK", "STOPPING", "SAFE_STOP", "FAULT")


def _mark_states(ax: Any, columns: dict[str, np.ndarray]) -> None:
    """Vertical lines where the supervisor changed state, labelled with the new state."""
    if "state" not in columns:
        return
    t, state = columns["time_s"], columns["state"]
    last = None
    for ti, si in zip(t, state, strict=True):
        if not np.isfinite(si) or si == last:
            continue
        if last is not None:
            ax.axvline(ti, color="C3", lw=0.8, ls=":")
            ax.annotate(
                STATE_NAMES[int(si)],
                (ti, 1.0),
                xycoords=("data", "axes fraction"),
                rotation=90,
                va="top",
                ha="right",
                fontsize=7,
                color="C3",
            )
        last = si


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def write_plots(
    columns: dict[str, np.ndarray], summary: dict[str, Any], out_dir: Path
) -> list[Path]:
    t = columns["time_s"]
    name = summary["scenario"]
    paths = []

    fig, ax = _figure(f"{name}: tracking (rms error {summary['rms_tracking_error']:.4f} rad/s)")
    ax.plot(t, columns["reference"], color="0.6", lw=1, label="reference r")
    ax.plot(t, columns["reference_model"], "--", color="C1", lw=1.2, label="reference model y_m")
    ax.plot(t, columns["velocity"], color="C0", lw=1, label="velocity y")
    ax.set_ylabel("velocity [rad/s]")
    ax.legend(loc="best")
    _mark_states(ax, columns)
    paths.append(_save(fig, out_dir / "tracking.png"))

    fig, ax = _figure(f"{name}: command ({summary['saturated_samples']} saturated samples)")
    ax.plot(t, columns["control"], color="C2", lw=1, label="command u")
    ax.plot(t, columns["applied_control"], ":", color="C3", lw=1, label="applied input")
    ax.set_ylabel("torque command")
    ax.legend(loc="best")
    _mark_states(ax, columns)
    paths.append(_save(fig, out_dir / "control.png"))

    fig, axes = plt.subplots(3, 1, figsize=(10, 7), dpi=100, sharex=True)
    for ax, key in zip(axes, ("a", "b", "d"), strict=True):
        ax.plot(t, columns[f"{key}_hat"], color="C0", lw=1.2, label=f"{key} estimate")
        ax.plot(t, columns[f"{key}_true"], "--", color="k", lw=1, label=f"{key} true")
        ax.set_ylabel(key)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best")
    axes[0].set_title(f"{name}: parameter estimates")
    axes[-1].set_xlabel("time [s]")
    paths.append(_save(fig, out_dir / "estimates.png"))

    fig, ax = _figure(f"{name}: prediction error")
    ax.plot(t, columns["prediction_error"], color="C4", lw=0.8)
    ax.set_ylabel("eps [rad/s]")
    paths.append(_save(fig, out_dir / "prediction_error.png"))
    return paths


def write_replay_plot(csv_path: Path) -> Path:
    """replay.png beside ``drivectl replay``'s CSV: this config's command and the recorded
    one over time."""
    import csv

    with csv_path.open() as f:
        rows = list(csv.DictReader(f))
    t = np.array([float(r["time_s"]) for r in rows])
    ours = np.array([float(r["command"]) for r in rows])
    recorded = np.array([float(r["recorded_command"] or "nan") for r in rows])
    fig, ax = _figure("replay: this config's command against the recorded one")
    ax.plot(t, recorded, lw=1.0, label="recorded")
    ax.plot(t, ours, lw=0.8, ls="--", label="this config")
    ax.set_ylabel("torque command [N m]")
    ax.legend(loc="best")
    return _save(fig, csv_path.with_suffix(".png"))


def write_identify_plot(
    velocity: np.ndarray,
    torque: np.ndarray,
    model: np.ndarray,
    ts: float,
    title: str,
    path: Path,
    reversal: int | None = None,
) -> Path:
    """identify.png: the measured speed against the fitted model driven by the same torque
    (from each direction's first sample alone), and the torque; ``reversal``: the first
    excited sample at minus the offset (the settling before it is not shown)."""
    t = np.arange(len(velocity)) * ts
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(10, 6), dpi=100, sharex=True)
    if reversal is not None:
        for ax in (top, bottom):
            ax.axvline(reversal * ts, color="0.5", lw=0.8, ls=":")
        top.annotate("reversed (its settling left out)", (reversal * ts, 0.0), fontsize=8)
    top.set_title(title)
    top.plot(t, velocity, lw=0.9, label="measured")
    top.plot(t, model, lw=0.9, ls="--", label="fitted model, from the torque alone")
    top.set_ylabel("speed [rad/s]")
    top.legend(loc="best")
    top.grid(True, alpha=0.3)
    bottom.step(t, torque, where="post", lw=0.8)
    bottom.set_ylabel("torque command")
    bottom.set_xlabel("time since the excitation began [s]")
    bottom.grid(True, alpha=0.3)
    return _save(fig, path)
