"""Where the velocity reference comes from: a known profile, or Setpoint frames."""

from __future__ import annotations

from typing import Protocol

from drivectl.codec import Setpoint
from drivectl.config.service import ReferenceConfig
from drivectl.core.reference import ProfileCursor, ReferenceProfile


class ReferenceSource(Protocol):
    """r[k] for the reference model and r[k+n] for the law (equal when nothing is known ahead)."""

    def at(self, k: int, now_s: float) -> tuple[float, float]: ...

    def on_setpoint(self, setpoint: Setpoint, now_s: float) -> None: ...

    @property
    def enable_request(self) -> bool: ...


class ProfileReference:
    """A profile in sample time t_k = k Ts, previewed n samples ahead."""

    __slots__ = ("_ahead", "_cursor", "_profile", "_ts")

    def __init__(self, profile: ReferenceProfile, sample_time_s: float, ahead_samples: int) -> None:
        self._profile = profile
        self._cursor = ProfileCursor(profile)
        self._ts = sample_time_s
        self._ahead = ahead_samples

    def at(self, k: int, now_s: float) -> tuple[float, float]:
        r = self._cursor.value_at(k * self._ts)
        return r, (self._profile.value_at((k + self._ahead) * self._ts) if self._ahead else r)

    def on_setpoint(self, setpoint: Setpoint, now_s: float) -> None:
        """A profile ignores setpoints."""

    @property
    def enable_request(self) -> bool:
        return True


class SetpointReference:
    """Setpoint frames: the latest value; stale after ``setpoint_timeout``, held for
    ``stale_hold``, then ramped to zero at ``stale_ramp`` rad/s^2."""

    __slots__ = ("_cfg", "_last_rx_s", "_value", "enable_request")

    def __init__(self, cfg: ReferenceConfig) -> None:
        self._cfg = cfg
        self._value = 0.0
        self._last_rx_s: float | None = None
        self.enable_request = False

    def on_setpoint(self, setpoint: Setpoint, now_s: float) -> None:
        self._value = setpoint.velocity_rad_s
        self._last_rx_s = now_s
        self.enable_request = setpoint.enable_request

    def stale(self, now_s: float) -> bool:
        return self._last_rx_s is None or now_s - self._last_rx_s > self._cfg.setpoint_timeout_s

    def at(self, k: int, now_s: float) -> tuple[float, float]:
        if self._last_rx_s is None:
            return 0.0, 0.0
        cfg = self._cfg
        ramp_s = now_s - self._last_rx_s - cfg.setpoint_timeout_s - cfg.stale_hold_s
        if ramp_s <= 0.0:
            return self._value, self._value
        magnitude = max(0.0, abs(self._value) - cfg.stale_ramp_rad_s2 * ramp_s)
        r = magnitude if self._value >= 0.0 else -magnitude
        return r, r


def make_reference(
    cfg: ReferenceConfig, sample_time_s: float, ahead_samples: int
) -> ProfileReference | SetpointReference:
    if cfg.source == "can":
        return SetpointReference(cfg)
    if cfg.profile is None:  # config validation requires one
        raise ValueError("reference source 'profile' needs a profile")
    return ProfileReference(cfg.profile, sample_time_s, ahead_samples)
