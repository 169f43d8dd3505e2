"""Write a simulation's samples, summary and (with matplotlib) its plots."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from drivectl.sim import COLUMNS, SimResult


def write_csv(columns: dict[str, np.ndarray], path: Path) -> None:
    table = np.column_stack([columns[name] for name in COLUMNS])
    np.savetxt(path, table, delimiter=",", header=",".join(COLUMNS), comments="", fmt="%.10g")


def write_outputs(result: SimResult, out_dir: Path) -> list[Path]:
    """samples.csv, summary.json and, if matplotlib is installed, the plots."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = [out_dir / "samples.csv", out_dir / "summary.json"]
    write_csv(result.columns, written[0])
    written[1].write_text(json.dumps(result.summary, indent=2) + "\n", encoding="utf-8")
    try:
        from drivectl.plots import write_plots
    except ImportError:
        return written
    written += write_plots(result.columns, result.summary, out_dir)
    return written


def format_summary(summary: dict[str, Any]) -> str:
    est = summary["final_estimate"]
    true = summary["final_true"]
    lines = [
        f"scenario            {summary['scenario']}  (seed {summary['seed']}, "
        f"{summary['samples']} samples, estimator {summary['estimator']}, "
        f"input_delay_samples {summary['input_delay_samples']})",
        f"rms tracking error  {summary['rms_tracking_error']:.5f} rad/s",
        f"max tracking error  {summary['max_abs_tracking_error']:.5f} rad/s",
        f"rms prediction err  {summary['rms_prediction_error']:.5f} rad/s",
        f"saturated samples   {summary['saturated_samples']}",
        f"final estimate      a={est['a']:.6f} b={est['b']:.6f} d={est['d']:.6f}",
        f"final true          a={true['a']:.6f} b={true['b']:.6f} d={true['d']:.6f}",
    ]
    return "\n".join(lines)
