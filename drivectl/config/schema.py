"""A tiny typed reader over parsed YAML that knows where each value came from.

``Node(source, path, value)``: every check failure is a ``ConfigError`` naming
the file, the dotted key path, what was expected and what was found.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable, Sequence
from typing import Any

from drivectl.errors import ConfigError


def describe(value: Any) -> str:
    """How a found value is shown in an error message."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f"the string {value!r}"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return repr(value)


def _range_text(gt: float | None, ge: float | None, lt: float | None, le: float | None) -> str:
    lo = "(" + f"{gt:g}" if gt is not None else ("[" + f"{ge:g}" if ge is not None else None)
    hi = f"{lt:g})" if lt is not None else (f"{le:g}]" if le is not None else None)
    if lo is not None and hi is not None:
        return f" in {lo}, {hi}"
    if gt is not None:
        return f" > {gt:g}"
    if ge is not None:
        return f" >= {ge:g}"
    if lt is not None:
        return f" < {lt:g}"
    if le is not None:
        return f" <= {le:g}"
    return ""


def _in_range(
    x: float, gt: float | None, ge: float | None, lt: float | None, le: float | None
) -> bool:
    return (
        (gt is None or x > gt)
        and (ge is None or x >= ge)
        and (lt is None or x < lt)
        and (le is None or x <= le)
    )


class Node:
    __slots__ = ("path", "source", "value")

    def __init__(self, source: str, path: str, value: Any) -> None:
        self.source = source
        self.path = path
        self.value = value

    def fail(self, expected: str, got: str | None = None) -> ConfigError:
        return ConfigError(
            self.source, self.path, expected, describe(self.value) if got is None else got
        )

    def child_path(self, key: str | int) -> str:
        if isinstance(key, int):
            return f"{self.path}[{key}]"
        return f"{self.path}.{key}" if self.path else key

    # -- mappings

    def keys(self, required: Iterable[str], optional: Iterable[str] = ()) -> None:
        """Require a mapping with these keys; unknown keys are errors, with a suggestion."""
        required = tuple(required)
        allowed = required + tuple(optional)
        if not isinstance(self.value, dict):
            raise self.fail("a mapping with keys " + ", ".join(allowed))
        for key in self.value:
            if key not in allowed:
                close = difflib.get_close_matches(str(key), allowed, n=1, cutoff=0.6)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise ConfigError(
                    self.source,
                    self.child_path(str(key)),
                    "one of " + ", ".join(allowed),
                    f"unknown key {key!r}{hint}",
                )
        for key in required:
            if key not in self.value:
                raise ConfigError(
                    self.source, self.child_path(key), "a value (required)", "nothing"
                )

    def __contains__(self, key: str) -> bool:
        return isinstance(self.value, dict) and key in self.value

    def __getitem__(self, key: str) -> Node:
        if key not in self:
            raise ConfigError(self.source, self.child_path(key), "a value (required)", "nothing")
        return Node(self.source, self.child_path(key), self.value[key])

    def get(self, key: str) -> Node | None:
        return self[key] if key in self else None  # noqa: SIM401 (this is get)

    # -- scalars

    def number(
        self,
        *,
        gt: float | None = None,
        ge: float | None = None,
        lt: float | None = None,
        le: float | None = None,
    ) -> float:
        expected = "a number" + _range_text(gt, ge, lt, le)
        v = self.value
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise self.fail(expected)
        x = float(v)
        if not math.isfinite(x):
            raise self.fail("a finite number" + _range_text(gt, ge, lt, le))
        if not _in_range(x, gt, ge, lt, le):
            raise self.fail(expected)
        return x

    def integer(self, *, ge: int | None = None, le: int | None = None) -> int:
        expected = "an integer" + _range_text(None, ge, None, le)
        v = self.value
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.fail(expected)
        if not _in_range(v, None, ge, None, le):
            raise self.fail(expected)
        return v

    def boolean(self) -> bool:
        if not isinstance(self.value, bool):
            raise self.fail("true or false")
        return self.value

    def string(self) -> str:
        if not isinstance(self.value, str) or not self.value.strip():
            raise self.fail("a non-empty string")
        return self.value

    def choice(self, options: Sequence[str]) -> str:
        """One of ``options`` (plain strings or a StrEnum's members), as a plain string."""
        options = [str(o) for o in options]
        expected = "one of " + ", ".join(options)
        if not isinstance(self.value, str):
            raise self.fail(expected)
        if self.value not in options:
            close = difflib.get_close_matches(self.value, options, n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise self.fail(expected, f"{self.value!r}{hint}")
        return self.value

    def interval(self, *, gt: float | None = None, ge: float | None = None) -> tuple[float, float]:
        """A ``[min, max]`` pair of finite numbers with min < max."""
        v = self.value
        if not isinstance(v, list) or len(v) != 2:
            raise self.fail("a pair [min, max]")
        lo = Node(self.source, self.child_path(0), v[0]).number(gt=gt, ge=ge)
        hi = Node(self.source, self.child_path(1), v[1]).number()
        if not lo < hi:
            raise self.fail("[min, max] with min < max", f"[{lo!r}, {hi!r}]")
        return lo, hi

    def items(self, *, min_length: int = 0) -> list[Node]:
        if not isinstance(self.value, list) or len(self.value) < min_length:
            raise self.fail(f"a list of at least {min_length} item(s)")
        return [Node(self.source, self.child_path(i), v) for i, v in enumerate(self.value)]
