"""Keys of a config or scenario document changed by path, before it is validated.

A path is dotted: ``estimator.kind``, ``plant.segments.0.inertia``; ``*`` stands for every
item of a list (``plant.segments.*.inertia``: every segment's).  ``set_key`` puts a value
there (a missing mapping key is added: validation then says whether the key exists);
``scale_key`` multiplies a number that is there.  Both return a new document (the given
one is left as it was) and raise ``KeyPathError`` naming the part that is not there.
Pure: documents in, documents out.
"""

from __future__ import annotations

import copy
from typing import Any


class KeyPathError(ValueError):
    """A path that does not lead into the document: ``str()`` says which part and why."""


def set_key(document: Any, path: str, value: Any) -> Any:
    out = copy.deepcopy(document)
    for parent, key in _places(out, path, create=True):
        parent[key] = copy.deepcopy(value)
    return out


def scale_key(document: Any, path: str, factor: float) -> Any:
    out = copy.deepcopy(document)
    for parent, key in _places(out, path, create=False):
        value = parent[key]
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise KeyPathError(f"{path}: a number to scale, got {type(value).__name__} {value!r}")
        parent[key] = value * factor
    return out


def values_at(document: Any, path: str) -> list[Any]:
    """The values a path leads to (one per list item under ``*``)."""
    return [parent[key] for parent, key in _places(document, path, create=False)]


def _places(document: Any, path: str, create: bool) -> list[tuple[Any, Any]]:
    parts = path.split(".")
    if not path or any(not p for p in parts):
        raise KeyPathError(f"{path!r}: a dotted key path such as estimator.kind")
    places: list[tuple[Any, Any]] = []
    _walk(document, parts, 0, create, places)
    return places


def _walk(node: Any, parts: list[str], i: int, create: bool, out: list[tuple[Any, Any]]) -> None:
    part, last = parts[i], i == len(parts) - 1
    where = ".".join(parts[: i + 1])
    if isinstance(node, list):
        if part == "*":
            indices = range(len(node))
        elif part.isdigit() and int(part) < len(node):
            indices = range(int(part), int(part) + 1)
        else:
            raise KeyPathError(f"{where}: an index below {len(node)} or *, got {part!r}")
        for k in indices:
            if last:
                out.append((node, k))
            else:
                _walk(node[k], parts, i + 1, create, out)
        return
    if not isinstance(node, dict):
        raise KeyPathError(f"{where}: {'.'.join(parts[:i]) or 'the top'} is no mapping or list")
    if part not in node:
        if not create:
            raise KeyPathError(f"{where}: no key {part!r} there")
        if not last:
            node[part] = {}
    if last:
        out.append((node, part))
    else:
        _walk(node[part], parts, i + 1, create, out)


def expand(document: Any, path: str) -> list[str]:
    """The path with each ``*`` written out: one path per place it leads to."""
    found: list[tuple[Any, list[str]]] = [(document, [])]
    for part in path.split("."):
        nxt: list[tuple[Any, list[str]]] = []
        for node, prefix in found:
            if isinstance(node, list) and part == "*":
                nxt += [(item, [*prefix, str(i)]) for i, item in enumerate(node)]
            elif isinstance(node, list):
                nxt.append((node[int(part)], [*prefix, part]))
            else:
                nxt.append((node.get(part) if isinstance(node, dict) else None, [*prefix, part]))
        found = nxt
    return [".".join(parts) for _, parts in found]
