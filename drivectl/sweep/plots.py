"""A sweep's plots (the optional extra ``plot``: matplotlib): the merit over the two drawn
parameters that explain it most, a panel per config under test, and its histogram."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import LogNorm

from drivectl.sweep.spec import SweepSpec
from drivectl.sweep.summary import explaining, spearman


def write_sweep_plots(spec: SweepSpec, rows: list[dict[str, Any]], out: Path) -> list[Path]:
    ok = [r for r in rows if r["status"] == "ok" and math.isfinite(r[spec.merit])]
    if not ok:
        return []
    written = [_histogram(spec, ok, out / "merit-histogram.png")]
    ranked = explaining(spec, ok)
    if len(ranked) >= 2:
        written.append(_scatter(spec, ok, ranked[:2], out / "merit-map.png"))
    return written


def _histogram(spec: SweepSpec, ok: list[dict[str, Any]], path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(9, 4.2), dpi=100)
    values = np.array([r[spec.merit] for r in ok])
    positive = values[values > 0]
    lo, hi = (positive.min(), positive.max()) if positive.size else (1e-6, 1.0)
    bins: Any = np.geomspace(lo, hi * 1.0001, 50) if hi > lo else 50
    for v in spec.variants:
        mine = [r[spec.merit] for r in ok if r["variant"] == v.index]
        ax.hist(mine, bins=bins, alpha=0.55, label=f"{v.label} ({len(mine)} runs)")
    if hi > lo:
        ax.set_xscale("log")
    ax.set_xlabel(spec.merit)
    ax.set_ylabel("runs")
    ax.set_title(f"sweep {spec.name}: {spec.merit}")
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    return _save(fig, path)


def _scatter(
    spec: SweepSpec, ok: list[dict[str, Any]], ranked: list[tuple[str, float]], path: Path
) -> Path:
    """A panel per config, each with its own colour scale (what explains one config's
    merit, not how the configs compare: the histogram shows that), its own rho."""
    (x_key, _), (y_key, _) = ranked
    n = len(spec.variants)
    fig, axes = plt.subplots(1, n, figsize=(5.6 * n, 4.6), dpi=100, squeeze=False)
    for ax, v in zip(axes[0], spec.variants, strict=True):
        mine = [r for r in ok if r["variant"] == v.index]
        if len(mine) < 2:
            continue
        x, y = (np.array([r[k] for r in mine]) for k in (x_key, y_key))
        merit = np.array([max(r[spec.merit], 1e-12) for r in mine])
        norm = LogNorm(merit.min(), merit.max()) if merit.max() > merit.min() else None
        dots = ax.scatter(x, y, c=merit, s=9, cmap="viridis", norm=norm)
        fig.colorbar(dots, ax=ax, label=spec.merit)
        ax.set_title(v.label, fontsize=9)
        ax.set_xlabel(f"{x_key} (rho {spearman(x, merit):+.2f})")
        ax.set_ylabel(f"{y_key} (rho {spearman(y, merit):+.2f})")
        ax.grid(True, alpha=0.3)
    fig.suptitle(f"sweep {spec.name}: {spec.merit} over the two parameters that explain it most")
    return _save(fig, path)


def _save(fig: Any, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
