"""What a sweep's table says, per config under test: the spread of each figure, the share
of runs that fell back, stopped or failed, and the worst runs with what was drawn for
them.  Pure: rows in, a summary and its lines out."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from drivectl.sweep.spec import SweepSpec
from drivectl.sweep.worker import FIGURES

NUMERIC = tuple(f for f in FIGURES if f != "worst_state")
QUANTILES = (5, 50, 95)
STOPPED = ("SAFE_STOP", "FAULT")  # the supervisor took the motor out (STOPPING: a ramp)
FELL_BACK = ("FALLBACK", "STOPPING", *STOPPED)


@dataclass(frozen=True)
class Spread:
    quantiles: tuple[float, ...]  # at QUANTILES, over the ok runs with a finite value
    maximum: float
    count: int


@dataclass(frozen=True)
class WorstRun:
    run_id: str
    merit: float
    drawn: dict[str, Any]


@dataclass(frozen=True)
class VariantSummary:
    index: int
    label: str
    runs: int
    failed: int
    fell_back: int
    stopped: int
    spreads: dict[str, Spread]
    worst: tuple[WorstRun, ...]
    errors: tuple[tuple[str, str], ...]  # (run id, error) of the first failed runs


@dataclass(frozen=True)
class SweepSummary:
    name: str
    merit: str
    planned: int
    recorded: int
    variants: tuple[VariantSummary, ...]


def spread(values: list[float]) -> Spread:
    finite = np.array([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if finite.size == 0:
        return Spread(tuple(math.nan for _ in QUANTILES), math.nan, 0)
    return Spread(
        tuple(float(q) for q in np.percentile(finite, QUANTILES)), float(finite.max()), finite.size
    )


def summarize(spec: SweepSpec, rows: list[dict[str, Any]]) -> SweepSummary:
    drawn_keys = [*spec.grid_keys, *(c.column for c in spec.changes), "seed"]
    variants = []
    for variant in spec.variants:
        mine = [r for r in rows if r["variant"] == variant.index]
        ok = [r for r in mine if r["status"] == "ok"]
        failed = [r for r in mine if r["status"] != "ok"]
        ranked = sorted(
            (r for r in ok if math.isfinite(r[spec.merit])), key=lambda r: -r[spec.merit]
        )
        variants.append(
            VariantSummary(
                index=variant.index,
                label=variant.label,
                runs=len(mine),
                failed=len(failed),
                fell_back=sum(r["worst_state"] in FELL_BACK for r in ok),
                stopped=sum(r["worst_state"] in STOPPED for r in ok),
                spreads={f: spread([r[f] for r in ok]) for f in NUMERIC},
                worst=tuple(
                    WorstRun(r["run_id"], r[spec.merit], {k: r[k] for k in drawn_keys})
                    for r in ranked[: spec.worst]
                ),
                errors=tuple((r["run_id"], r["error"]) for r in failed[:3]),
            )
        )
    return SweepSummary(spec.name, spec.merit, spec.runs, len(rows), tuple(variants))


def _share(n: int, total: int) -> str:
    return f"{100.0 * n / total:.1f} %" if total else "-"


def _value(v: Any) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def summary_lines(summary: SweepSummary, commands: dict[str, str]) -> list[str]:
    """The printed summary; ``commands``: the ``drivectl sim`` line of each worst run."""
    lines = [
        f"sweep {summary.name}: {summary.recorded} of {summary.planned} runs recorded, "
        f"ranked by {summary.merit}"
    ]
    head = f"  {'figure':<24}" + "".join(f"{f'p{q}':>11}" for q in QUANTILES) + f"{'max':>11}"
    for v in summary.variants:
        ok = v.runs - v.failed
        lines += [
            "",
            f"variant {v.index}: {v.label}",
            f"  {v.runs} runs: {v.failed} failed, of the rest {_share(v.fell_back, ok)} fell back "
            f"to the PI at least once, {_share(v.stopped, ok)} were stopped (SAFE_STOP or FAULT)",
            head,
        ]
        for name, s in v.spreads.items():
            cells = "".join(f"{q:>11.4g}" for q in s.quantiles) + f"{s.maximum:>11.4g}"
            lines.append(f"  {name:<24}{cells if s.count else '    (no run has one)'}")
        for run_id, error in v.errors:
            lines.append(f"  failed {run_id}: {error}")
        if v.worst:
            lines.append(f"  worst {len(v.worst)} by {summary.merit}:")
        for w in v.worst:
            drawn = ", ".join(f"{k} {_value(x)}" for k, x in w.drawn.items())
            lines.append(f"    {w.run_id}  {w.merit:.4g}  ({drawn})")
            if w.run_id in commands:
                lines.append(f"      {commands[w.run_id]}")
    return lines


def summary_document(summary: SweepSummary) -> dict[str, Any]:
    """The summary as JSON-ready data (summary.json)."""

    def number(x: float) -> float | None:
        return x if math.isfinite(x) else None

    return {
        "name": summary.name,
        "merit": summary.merit,
        "planned": summary.planned,
        "recorded": summary.recorded,
        "variants": [
            {
                "index": v.index,
                "label": v.label,
                "runs": v.runs,
                "failed": v.failed,
                "fell_back": v.fell_back,
                "stopped": v.stopped,
                "figures": {
                    name: {
                        **{f"p{q}": number(x) for q, x in zip(QUANTILES, s.quantiles, strict=True)},
                        "max": number(s.maximum),
                        "count": s.count,
                    }
                    for name, s in v.spreads.items()
                },
                "worst": [{"run_id": w.run_id, "merit": w.merit, **w.drawn} for w in v.worst],
                "errors": [{"run_id": r, "error": e} for r, e in v.errors],
            }
            for v in summary.variants
        ],
    }


def _ranks(x: np.ndarray) -> np.ndarray:
    """Ranks from 0, ties given their mean rank."""
    order = np.argsort(x, kind="mergesort")
    ranks = np.empty(len(x))
    ranks[order] = np.arange(len(x))
    _, inverse, counts = np.unique(x, return_inverse=True, return_counts=True)
    return np.asarray((np.bincount(inverse, weights=ranks) / counts)[inverse])


def spearman(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman's rank correlation (nan when either is constant)."""
    rx, ry = _ranks(x), _ranks(y)
    if rx.std() == 0.0 or ry.std() == 0.0:
        return math.nan
    return float(np.corrcoef(rx, ry)[0, 1])


def explaining(spec: SweepSpec, rows: list[dict[str, Any]]) -> list[tuple[str, float]]:
    """The drawn numeric parameters by how much they explain the merit (|Spearman's rho|
    over the ok runs of each config, the largest of them), most first."""
    out = []
    for change in spec.changes:
        best = math.nan
        for variant in spec.variants:
            ok = [
                r
                for r in rows
                if r["variant"] == variant.index
                and r["status"] == "ok"
                and isinstance(r[change.column], float)
                and math.isfinite(r[spec.merit])
            ]
            if len(ok) < 3:
                continue
            rho = spearman(
                np.array([r[change.column] for r in ok]), np.array([r[spec.merit] for r in ok])
            )
            if math.isfinite(rho) and not abs(rho) <= abs(best):
                best = rho
        if math.isfinite(best):
            out.append((change.column, best))
    return sorted(out, key=lambda item: -abs(item[1]))
