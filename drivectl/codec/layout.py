"""Compile a DBC message once into shifts and masks; the hot path only packs and unpacks.

Only Intel (little-endian) signals are supported; the compiler says so for
any other.  For a signed signal the most negative raw value is reserved as
"not available" (decoded as NaN, refused on encode).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from drivectl.errors import FrameError

NON_FINITE = "non_finite"
OUT_OF_RANGE = "out_of_range"


@dataclass(frozen=True, slots=True)
class SignalLayout:
    name: str
    shift: int
    length: int
    signed: bool
    scale: float
    offset: float
    minimum: float
    maximum: float
    integer: bool  # scale 1, offset 0: decoded as int

    @property
    def mask(self) -> int:
        return (1 << self.length) - 1


def _inverse_scale(scale: float) -> float | None:
    """1/scale when it is an integer (decode by exact division), else None."""
    inv = 1.0 / scale
    return float(round(inv)) if abs(inv - round(inv)) < 1e-9 * inv else None


def _needs_range_check(s: SignalLayout) -> bool:
    lo = (-(1 << (s.length - 1)) + 1 if s.signed else 0) * s.scale + s.offset
    hi = ((1 << (s.length - 1)) - 1 if s.signed else s.mask) * s.scale + s.offset
    return lo < s.minimum or hi > s.maximum


def _unpack_source(signals: Sequence[SignalLayout]) -> str:
    """``unpack(data)``: the physical values, or NON_FINITE / OUT_OF_RANGE (strings)."""
    lines = ["def unpack(data):", "    raw = from_bytes(data, 'little')"]
    items = []
    for i, s in enumerate(signals):
        field = f"(raw >> {s.shift}) & {s.mask:#x}" if s.shift else f"raw & {s.mask:#x}"
        inverse = _inverse_scale(s.scale)
        scaled = f"v{i} / {inverse!r}" if inverse else f"v{i} * {s.scale!r}"
        if s.offset:
            scaled += f" + {s.offset!r}"
        if s.integer and not s.signed and not _needs_range_check(s):
            items.append(field)
            continue
        lines.append(f"    v{i} = {field}")
        if s.signed:
            sign = 1 << (s.length - 1)
            lines += [
                f"    if v{i} & {sign:#x}:",
                f"        v{i} -= {1 << s.length:#x}",
                f"        if v{i} == {-sign}:",
                "            return NON_FINITE",
            ]
        if not s.integer:
            lines.append(f"    v{i} = {scaled}")
        if _needs_range_check(s):
            lines.append(f"    if not {s.minimum!r} <= v{i} <= {s.maximum!r}:")
            lines.append("        return OUT_OF_RANGE")
        items.append(f"v{i}")
    lines.append("    return [" + ", ".join(items) + "]")
    return "\n".join(lines)


def _pack_source(signals: Sequence[SignalLayout], length: int) -> str:
    lines = ["def pack(values):"]
    parts = []
    for i, s in enumerate(signals):
        lines.append(f"    v{i} = values[{i}]")
        lines.append(f"    if not {s.minimum!r} <= v{i} <= {s.maximum!r}:")
        lines.append(f"        refuse({i}, v{i})")
        inverse = _inverse_scale(s.scale)
        offset = f"(v{i} - {s.offset!r})" if s.offset else f"v{i}"
        if s.integer:
            r = f"int(v{i})"
        elif inverse:
            r = f"round({offset} * {inverse!r})"
        else:
            r = f"round({offset} / {s.scale!r})"
        parts.append(f"(({r} & {s.mask:#x}) << {s.shift})" if s.shift else f"({r} & {s.mask:#x})")
    lines.append("    raw = " + " | ".join(parts))
    lines.append(f"    return raw.to_bytes({length}, 'little')")
    return "\n".join(lines)


class MessageLayout:
    """A compiled message: its signals, and pack/unpack generated once for them.

    The generated functions are plain expressions of shifts, masks and the
    DBC's scales (``source()`` shows them); tests check them against cantools.
    ``unpack`` returns the values, or the string NON_FINITE (a signed signal's
    "not available" raw value) or OUT_OF_RANGE (outside the DBC's [min, max]).
    """

    __slots__ = ("frame_id", "length", "name", "pack", "signals", "unpack")

    def __init__(
        self, name: str, frame_id: int, length: int, signals: tuple[SignalLayout, ...]
    ) -> None:
        self.name = name
        self.frame_id = frame_id
        self.length = length
        self.signals = signals
        scope: dict[str, Any] = {
            "from_bytes": int.from_bytes,
            "nan": math.nan,
            "refuse": self._refuse,
            "NON_FINITE": NON_FINITE,
            "OUT_OF_RANGE": OUT_OF_RANGE,
        }
        exec(compile(self.source(), f"<layout {name}>", "exec"), scope)
        self.unpack: Callable[[bytes | bytearray], list[float] | str] = scope["unpack"]
        self.pack: Callable[[Sequence[float]], bytes] = scope["pack"]

    def source(self) -> str:
        return _unpack_source(self.signals) + "\n\n" + _pack_source(self.signals, self.length)

    def index(self, name: str) -> int:
        for i, s in enumerate(self.signals):
            if s.name == name:
                return i
        raise FrameError(f'Expected signal "{name}" in message "{self.name}", but it is missing.')

    def _refuse(self, i: int, v: float) -> None:
        s = self.signals[i]
        raise FrameError(
            f'Expected signal "{s.name}" value in [{s.minimum:g}, {s.maximum:g}] '
            f'in message "{self.name}", but got {v!r}.'
        )


def compile_message(message: Any) -> MessageLayout:
    """A cantools Message -> MessageLayout."""
    signals = []
    for sig in message.signals:
        if sig.byte_order != "little_endian":
            raise FrameError(
                f'Expected Intel byte order for signal "{sig.name}" in message '
                f'"{message.name}", but got {sig.byte_order}.'
            )
        scale = float(sig.scale)
        offset = float(sig.offset)
        lo = -(1 << (sig.length - 1)) + 1 if sig.is_signed else 0
        hi = (1 << (sig.length - 1)) - 1 if sig.is_signed else (1 << sig.length) - 1
        minimum = float(sig.minimum) if sig.minimum is not None else lo * scale + offset
        maximum = float(sig.maximum) if sig.maximum is not None else hi * scale + offset
        signals.append(
            SignalLayout(
                name=sig.name,
                shift=sig.start,
                length=sig.length,
                signed=bool(sig.is_signed),
                scale=scale,
                offset=offset,
                minimum=minimum,
                maximum=maximum,
                integer=scale == 1.0 and offset == 0.0,
            )
        )
    return MessageLayout(message.name, message.frame_id, message.length, tuple(signals))
