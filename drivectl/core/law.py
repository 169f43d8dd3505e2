"""The certainty-equivalent control law, its n-step predictor and command shaping.

With estimates (a, b, d), the reference model (a_m, b_m) and n samples of
input delay, the command u[k] first acts over [t_k+n, t_k+n+1).  The law
predicts y[k+n] from y[k] and the n commands already sent but not yet applied,

    y^[k+j+1] = a y^[k+j] + b u[k-n+j] + d,   j = 0 .. n-1,

then matches the reference model from there:

    u_ce[k] = ((a_m - a) y^[k+n] + b_m r[k+n] - d) / max(b, b_min).

For n = 0 this is exactly the lesson's law.
"""

from __future__ import annotations

from collections.abc import Iterable

from drivectl.fast import finite


def predict(
    y: float,
    a: float,
    b: float,
    d: float,
    pending: Iterable[float],
    coulomb: float = 0.0,
    width: float = 0.0,
) -> float:
    """Run the estimated model forward over the commands already sent, oldest first; with
    ``coulomb`` (command units) each less the friction at the predicted speed."""
    if coulomb:
        for u in pending:
            y = a * y + b * (u - coulomb * friction_sign(y, width)) + d
        return y
    for u in pending:
        y = a * y + b * u + d
    return y


def friction_sign(v: float, width: float = 0.0) -> float:
    """The sign of a speed for Coulomb friction: linear within +-``width`` (no chatter at
    rest), 0 at standstill."""
    if width > 0.0 and -width < v < width:
        return v / width
    return 1.0 if v > 0.0 else -1.0 if v < 0.0 else 0.0


def certainty_equivalent(
    y_pred: float,
    reference: float,
    a: float,
    b: float,
    d: float,
    a_m: float,
    b_m: float,
    b_min: float,
) -> float:
    """The unsaturated command that makes the next sample match the reference model."""
    return ((a_m - a) * y_pred + b_m * reference - d) / (b if b > b_min else b_min)


def shape(u_ce: float, u_prev: float, torque_limit: float, max_step: float) -> float:
    """Rate limit against the previous command, then saturate at +-torque_limit.

    A non-finite u_ce is treated as a request for zero torque.  If |u_prev| is
    within the limit the result satisfies both limits at once.
    """
    if not finite(u_ce):
        u_ce = 0.0
    lo = u_prev - max_step
    hi = u_prev + max_step
    u = lo if u_ce < lo else (hi if u_ce > hi else u_ce)
    if u > torque_limit:
        return torque_limit
    if u < -torque_limit:
        return -torque_limit
    return u
