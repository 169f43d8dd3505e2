"""Compile a DBC message once into shifts and masks; the hot path only packs and unpacks.

Only Intel (little-endian) signals are supported; the compiler says so for
any other.  For a signed signal the most negative raw value is reserved as
"not available" (decoded as NaN, refused on encode).  A float signal (the DBC's
``SIG_VALTYPE_ ... : 1``, cantools' ``is_float``) must be an IEEE-754 float32 of 32
bits: decoded as the float it holds (nan and infinities are NON_FINITE), encoded from
a finite value in its range; a double (64 bits) is refused at compile time.
"""

from __future__ import annotations

import functools
import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from types import CodeType
from typing import Any, TypeVar, cast

import cantools

from drivectl.errors import FrameError
from drivectl.fast import new_record


@functools.lru_cache(maxsize=256)
def _code(source: str, filename: str) -> CodeType:
    """The generated source compiled once per process: a sweep builds the same codecs for
    every run (7 % of a lesson run's time; tools/bench_sweep.py).  The code object holds
    no state: each ``_compile`` runs it in a scope of its own."""
    return compile(source, filename, "exec")


NON_FINITE = "non_finite"
OUT_OF_RANGE = "out_of_range"
T = TypeVar("T")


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
    is_float: bool = False  # an IEEE-754 float32

    @property
    def mask(self) -> int:
        return (1 << self.length) - 1


FLOAT32_MAX = 3.4028234663852886e38
_F32 = struct.Struct("<f")
_U32 = struct.Struct("<I")


def f32_from_bits(bits: int) -> float:
    """The float32 whose bit pattern is ``bits`` (0 .. 2**32 - 1)."""
    return float(_F32.unpack(_U32.pack(bits))[0])


def f32_to_bits(value: float) -> int:
    """The bit pattern of ``value`` rounded to float32 (finite, within float32's range)."""
    return int(_U32.unpack(_F32.pack(value))[0])


def _inverse_scale(scale: float) -> float | None:
    """1/scale when it is an integer (decode by exact division), else None."""
    inv = 1.0 / scale
    return float(round(inv)) if abs(inv - round(inv)) < 1e-9 * inv else None


def _needs_range_check(s: SignalLayout) -> bool:
    if s.is_float:
        return s.minimum > -FLOAT32_MAX or s.maximum < FLOAT32_MAX
    lo = (-(1 << (s.length - 1)) + 1 if s.signed else 0) * s.scale + s.offset
    hi = ((1 << (s.length - 1)) - 1 if s.signed else s.mask) * s.scale + s.offset
    return lo < s.minimum or hi > s.maximum


def _decode_lines(i: int, s: SignalLayout, as_bool: bool = False) -> tuple[list[str], str]:
    """Statements that check signal ``i`` of ``raw`` and the expression of its value."""
    field = f"(raw >> {s.shift}) & {s.mask:#x}" if s.shift else f"raw & {s.mask:#x}"
    if s.is_float:
        lines = [
            f"    v{i} = f32({field})",
            f"    if v{i} - v{i} != 0.0:",
            "        return NON_FINITE",
        ]
        if _needs_range_check(s):
            lines.append(f"    if not {s.minimum!r} <= v{i} <= {s.maximum!r}:")
            lines.append("        return OUT_OF_RANGE")
        return lines, f"v{i}"
    if as_bool and s.length == 1 and not s.signed and s.integer:
        return [], f"{field} != 0"
    if s.integer and not s.signed and not _needs_range_check(s):
        return [], field
    inverse = _inverse_scale(s.scale)
    scaled = f"v{i} / {inverse!r}" if inverse else f"v{i} * {s.scale!r}"
    if s.offset:
        scaled += f" + {s.offset!r}"
    lines = [f"    v{i} = {field}"]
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
    return lines, f"v{i}"


def _reader_source(signals: Sequence[SignalLayout], wanted: Sequence[int] | None) -> str:
    """``read(raw)`` from the frame as a little-endian integer: every signal is checked;
    the wanted ones (all, as a list, when None) are returned, 1-bit flags as bools
    to ``make``; NON_FINITE / OUT_OF_RANGE (strings) when a check fails."""
    lines = ["def read(raw):"]
    exprs: dict[int, str] = {}
    for i, s in enumerate(signals):
        unchecked = s.is_float or (not _needs_range_check(s) and not s.signed)
        if wanted is not None and i not in wanted and unchecked:
            continue  # nothing to return (an unwanted float's nan is not the frame's fault)
        body, expr = _decode_lines(i, s, as_bool=wanted is not None)
        lines += body
        exprs[i] = expr
    if wanted is None:
        lines.append("    return [" + ", ".join(exprs.values()) + "]")
    else:
        # make: a NamedTuple class, built without its Python-level __new__ (per-sample path)
        lines.append("    return new(make, (" + ", ".join(exprs[i] for i in wanted) + ",))")
    return "\n".join(lines)


def _writer_source(signals: Sequence[SignalLayout], given: Sequence[int] | None) -> str:
    """``write(...)`` -> the frame as an integer: from a list of every signal's value
    (``given`` None), or from positional arguments for the given signals (others 0)."""
    if given is None:
        lines = ["def write(values):"] + [f"    v{i} = values[{i}]" for i in range(len(signals))]
        order = list(range(len(signals)))
    else:
        lines = ["def write(" + ", ".join(f"v{i}" for i in given) + "):"]
        order = list(given)
    parts = []
    for i in order:
        s = signals[i]
        lines.append(f"    if not {s.minimum!r} <= v{i} <= {s.maximum!r}:")
        lines.append(f"        refuse({i}, v{i})")
        inverse = _inverse_scale(s.scale)
        offset = f"(v{i} - {s.offset!r})" if s.offset else f"v{i}"
        if s.is_float:
            r = f"f32_bits(v{i})"
        elif s.integer:
            r = f"int(v{i})"
        elif inverse:
            r = f"round({offset} * {inverse!r})"
        else:
            r = f"round({offset} / {s.scale!r})"
        parts.append(f"(({r} & {s.mask:#x}) << {s.shift})" if s.shift else f"({r} & {s.mask:#x})")
    lines.append("    return " + (" | ".join(parts) if parts else "0"))
    return "\n".join(lines)


class MessageLayout:
    """A compiled message: its signals, and pack/unpack generated once for them.

    The generated functions are plain expressions of shifts, masks and the
    DBC's scales (``source()`` shows them); tests check them against cantools.
    ``unpack`` returns the values, or the string NON_FINITE (a signed signal's
    "not available" raw value) or OUT_OF_RANGE (outside the DBC's [min, max]).
    ``read_int`` / ``write_int`` do the same on the frame as a little-endian
    integer, and ``reader`` / ``writer`` generate typed variants for a few
    signals (the per-sample path of the wire profiles).
    """

    __slots__ = ("frame_id", "length", "name", "read_int", "signals", "write_int")

    def __init__(
        self, name: str, frame_id: int, length: int, signals: tuple[SignalLayout, ...]
    ) -> None:
        self.name = name
        self.frame_id = frame_id
        self.length = length
        self.signals = signals
        self.read_int: Callable[[int], list[float] | str] = self._compile(
            _reader_source(signals, None), "read", None
        )
        self.write_int: Callable[[Sequence[float]], int] = self._compile(
            _writer_source(signals, None), "write", None
        )

    def _compile(self, source: str, fn: str, make: Any) -> Any:
        scope: dict[str, Any] = {
            "refuse": self._refuse,
            "make": make,
            "new": new_record,
            "f32": f32_from_bits,
            "f32_bits": f32_to_bits,
            "NON_FINITE": NON_FINITE,
            "OUT_OF_RANGE": OUT_OF_RANGE,
        }
        exec(_code(source, f"<layout {self.name}>"), scope)
        return scope[fn]

    def source(self) -> str:
        return _reader_source(self.signals, None) + "\n\n" + _writer_source(self.signals, None)

    def unpack(self, data: bytes | bytearray) -> list[float] | str:
        return self.read_int(int.from_bytes(data, "little"))

    def pack(self, values: Sequence[float]) -> bytes:
        return self.write_int(values).to_bytes(self.length, "little")

    def reader(self, names: Sequence[str], make: type[T]) -> Callable[[int], T | str]:
        """``read(raw)``: every signal checked, a ``make`` (a NamedTuple class) of the named
        values returned (1-bit signals as bools), or NON_FINITE / OUT_OF_RANGE."""
        if not issubclass(make, tuple):
            raise TypeError(f"Expected a NamedTuple class, but got {make!r}.")
        wanted = [self.index(n) for n in names]
        return cast(
            "Callable[[int], T | str]",
            self._compile(_reader_source(self.signals, wanted), "read", make),
        )

    def writer(self, names: Sequence[str]) -> Callable[..., int]:
        """``write(*values of names)`` -> the frame as an integer, the other signals 0;
        FrameError when a value is outside its signal's range."""
        given = [self.index(n) for n in names]
        return cast(
            "Callable[..., int]", self._compile(_writer_source(self.signals, given), "write", None)
        )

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
        is_float = bool(sig.is_float)
        if is_float and sig.length != 32:
            raise FrameError(
                f'Expected a float signal of 32 bits (float32) for "{sig.name}" in message '
                f'"{message.name}", but got {sig.length} bits.'
            )
        scale = float(sig.scale)
        offset = float(sig.offset)
        if is_float and (scale, offset) != (1.0, 0.0):
            raise FrameError(
                f'Expected scale 1 and offset 0 for the float signal "{sig.name}" in message '
                f'"{message.name}", but got ({scale:g}, {offset:g}).'
            )
        lo = -(1 << (sig.length - 1)) + 1 if sig.is_signed else 0
        hi = (1 << (sig.length - 1)) - 1 if sig.is_signed else (1 << sig.length) - 1
        if is_float:
            lo, hi = -FLOAT32_MAX, FLOAT32_MAX
        minimum = float(sig.minimum) if sig.minimum is not None else lo * scale + offset
        maximum = float(sig.maximum) if sig.maximum is not None else hi * scale + offset
        if is_float:  # never wider than float32 holds (an encode would overflow)
            minimum, maximum = max(minimum, -FLOAT32_MAX), min(maximum, FLOAT32_MAX)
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
                integer=scale == 1.0 and offset == 0.0 and not is_float,
                is_float=is_float,
            )
        )
    return MessageLayout(message.name, message.frame_id, message.length, tuple(signals))


def compile_database(dbc_text: str) -> dict[str, MessageLayout]:
    """Every message of a DBC's text, compiled; FrameError for a file cantools refuses."""
    try:
        db = cantools.database.load_string(dbc_text, database_format="dbc")
    except Exception as exc:  # cantools raises several kinds
        raise FrameError(f"Expected a valid DBC file, but got: {exc}") from None
    if not isinstance(db, cantools.database.can.Database):
        raise FrameError(f"Expected a CAN database, but got {type(db).__name__}.")
    return {m.name: compile_message(m) for m in db.messages}
