"""What ``drivectl identify`` prints and writes: the report, the config snippet, the data."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from drivectl.core.commission import HEADROOM, LOAD_SHARE, NOISE_FACTOR, RATIO_FACTOR
from drivectl.core.diagnose import Coulomb
from drivectl.identify import Outcome, Report


def report_lines(report: Report, outcome: Outcome, torque_limit: float) -> list[str]:
    exc = outcome.excitation
    s0 = exc.settings
    seen = exc.velocity[np.isfinite(exc.velocity)]
    excitation = (
        f"excitation: {s0.excite_samples * s0.sample_time_s:g} s of PRBS +-{s0.amplitude:g} "
        f"(each level {s0.hold_samples * s0.sample_time_s:g} s) on a PI holding "
        f"{s0.speed_offset_rad_s:g} rad/s"
        + (f"; speed {seen.min():.3g} to {seen.max():.3g} rad/s" if len(seen) else "")
        + f"; the speed guard turned {exc.guarded} levels"
    )
    found = report.found
    best = found.best
    r = found.ratios
    s = report.suggestion
    ha, hb, hd = best.half_width_95
    lines = [
        excitation,
        f"fit of {report.samples} samples at sample_time {found.sample_time_s:g} s"
        + (" (a run stopped early: partial)" if report.partial else ""),
        "input delay by residual spread: "
        + ", ".join(
            f"{f.delay_samples}: {f.residual_std:.4g}" + (" <-" if f is best else "")
            for f in found.fits
        )
        + " rad/s",
        f"a {best.a:.6g} +- {ha:.2g}   b {best.b:.6g} +- {hb:.2g}   d {best.d:.6g} +- {hd:.2g}"
        "   (95 %)",
        f"noise: one-step prediction error {best.residual_std:.4g} rad/s RMS",
        f"motor, as ratios to its inertia: B/J {r.friction_per_inertia_1_s:.4g} 1/s, "
        f"Kt/J {r.torque_constant_per_inertia:.4g} rad/s^2 per unit, "
        f"load/J {r.load_per_inertia_rad_s2:.4g} rad/s^2 "
        "(check them against the datasheet: J/B is the mechanical time constant)",
        coulomb_line(report, torque_limit),
    ]
    if s.time_constant_s is None:
        top = max((abs(w1) for _, w1 in s.steps), default=math.nan)
        lines.append(
            f"reference model: the torque limit {torque_limit:g} cannot hold {top:g} rad/s with "
            f"{(1 - HEADROOM) * 100:.0f} % to spare: no time constant suggested"
        )
    else:
        lines.append(
            f"reference model: time constant {s.time_constant_s:.3g} s is the fastest the torque "
            f"limit {torque_limit:g} follows on {_steps(s.steps)} with "
            f"{(1 - HEADROOM) * 100:.0f} % to spare"
        )
    return lines


def coulomb_line(report: Report, torque_limit: float) -> str:
    """What the fit says of Coulomb friction (a torque against the motion of constant size)."""
    f = report.found.best
    verdict = report.coulomb
    if verdict is Coulomb.NOT_FITTED:
        return (
            "Coulomb friction: not told apart from the load (the run went one way: without "
            "--one-direction it reverses)"
        )
    fc = f.coulomb_torque
    half = abs(f.c_half_width_95 / f.b)
    measured = f"{fc:.3g} +- {half:.2g} torque units"
    if verdict is Coulomb.NOT_JUDGED:
        return (
            f"Coulomb friction: {measured} fitted, not judged: the fit misses dynamics (the "
            "warnings), and a misfit moves it too"
        )
    if verdict is Coulomb.NONE:
        return f"Coulomb friction: none told apart from zero ({measured})"
    if verdict is Coulomb.AIDING:
        return (
            f"Coulomb friction: {measured} fitted, helping the motion: not friction (the warnings)"
        )
    fc_j = report.found.ratios.coulomb_per_inertia_rad_s2
    return (
        f"Coulomb friction: {measured} ({abs(fc) / torque_limit * 100:.0f} % of the torque limit; "
        f"Fc/J {fc_j:.4g} rad/s^2): the command that just balances it, against the motion"
    )


def snippet_text(report: Report, source: str, axis: str | None, time_constant_s: float) -> str:
    """The config keys identify suggests, with where each came from (YAML to paste);
    ``time_constant_s``: the config's reference model, set only if it is faster than the
    torque limit follows (else a comment with the fastest)."""
    s = report.suggestion
    f = report.found.best
    rg = s.ranges
    box = s.bounds
    where = f"{source}" + (f", axis {axis} (under its axes: entry)" if axis else "")
    out = [
        f"# drivectl identify: suggested keys for {where}",
        f"# from {report.samples} samples at sample_time {s.sample_time_s:g} s"
        + ("; the run stopped early (partial)" if report.partial else ""),
        *(f"# WARNING: {w}" for w in report.warnings),
    ]
    spare = f"({(1 - HEADROOM) * 100:.0f} % to spare)"
    if s.time_constant_s is None:
        out.append("# reference_model: the torque limit cannot hold the top speed: none suggested")
    elif time_constant_s < s.time_constant_s:
        out += [
            "reference_model:",
            f"  time_constant: {s.time_constant_s:.4g}   # s: yours ({time_constant_s:g}) is "
            f"faster than the torque limit follows on the steps {_steps(s.steps)} {spare}",
        ]
    else:
        out.append(
            f"# reference_model: yours ({time_constant_s:g} s) the torque limit follows; the "
            f"fastest it follows on the steps {_steps(s.steps)} is {s.time_constant_s:.4g} s "
            f"{spare}"
        )
    noise = (
        f"  # dead_zone: yours: the prediction error's spread {f.residual_std:.4g} rad/s is "
        "more than noise (the warnings), no noise prior"
        if s.dead_zone_rad_s is None
        else f"  dead_zone: {s.dead_zone_rad_s:.4g}   # rad/s: the noise prior, {NOISE_FACTOR:g} x "
        f"the prediction error's spread {f.residual_std:.4g}"
    )
    out += [
        "estimator:",
        noise,
        f"  initial: {{a: {s.initial.a:.8g}, b: {s.initial.b:.8g}, d: {s.initial.d:.8g}}}",
        f"  initial_spread: {{a: {s.initial_spread.a:.3g}, b: {s.initial_spread.b:.3g}, "
        f"d: {s.initial_spread.d:.3g}}}   # the fit's 95 % half-widths (kind rls)"
        + ("; d's at least the Coulomb term" if report.coulomb is not Coulomb.NOT_FITTED else ""),
        "  # bounds replace physical_bounds; (a, b, d) hold at this sample_time only. They hold",
        f"  # B/J {_range(rg.friction_per_inertia_1_s)} 1/s, Kt/J "
        f"{_range(rg.torque_constant_per_inertia)} rad/s^2 per unit, load/J "
        f"{_range(rg.load_per_inertia_rad_s2)} rad/s^2:",
        f"  # the fit's 95 % intervals widened {RATIO_FACTOR:g}x either way, the load "
        + ("and the Coulomb friction " if report.coulomb is not Coulomb.NOT_FITTED else "")
        + f"{RATIO_FACTOR:g}x plus {LOAD_SHARE * 100:.0f} % of the torque limit",
        "  bounds:",
        f"    a: [{box.a_min:.8g}, {box.a_max:.8g}]",
        f"    b: [{box.b_min:.8g}, {box.b_max:.8g}]",
        f"    d: [{box.d_min:.8g}, {box.d_max:.8g}]",
        "control:",
        f"  input_delay_samples: {s.input_delay_samples}   # chosen by the data (0..3 tried)",
    ]
    if s.coulomb_friction:
        out.append(
            f"  coulomb_friction: {s.coulomb_friction:.4g}   # command units: the fit's Coulomb "
            "friction; the law adds it against the motion it asks for"
        )
    if report.lag_in_the_drive:
        out += [
            "safety:",
            f"  delay_mismatch: warn   # the data's delay {s.input_delay_samples} is the drive's "
            f"announced {report.announced_delay} and a lag in its torque loop: with fallback "
            "the daemon would hold FALLBACK",
        ]
    return "\n".join(out) + "\n"


def write_data(path: Path, outcome: Outcome, sample_time_s: float) -> Path:
    """The excited samples as the controller saw them (k from the excitation's start)."""
    exc = outcome.excitation
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["k", "time_s", "velocity_rad_s", "torque"])
        for k, (y, u) in enumerate(zip(exc.velocity, exc.torque, strict=True)):
            w.writerow([k, f"{k * sample_time_s:.6g}", repr(float(y)), repr(float(u))])
    return path


def _range(pair: tuple[float, float]) -> str:
    return f"{pair[0]:.4g} to {pair[1]:.4g}"


def _steps(steps: tuple[tuple[float, float], ...]) -> str:
    shown = ", ".join(f"{a:.3g}->{b:.3g}" for a, b in steps[:6])
    return shown + (f" and {len(steps) - 6} more" if len(steps) > 6 else "") + " rad/s"
