"""Reading JSON documents with exact, one-line errors (file, JSON path, fix).

The loaders of rigs, motions and shots walk their document with `Node`, which
knows where it is (``bones[3].parent``) and reports a missing field, a wrong
type, a non-finite number or an unknown field (with a "did you mean"
suggestion) as a `SchemaError`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, overload

from .errors import JsonSyntaxError, SchemaError, SakugaError, did_you_mean

_MISSING = object()

KIND_NAMES = {
    "number": "a number",
    "integer": "an integer",
    "string": "a string",
    "boolean": "true or false",
    "object": "an object",
    "array": "an array",
}


def _reject_duplicate_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    seen: dict[str, Any] = {}
    for key, value in pairs:
        if key in seen:
            raise _DuplicateKey(key)
        seen[key] = value
    return seen


class _DuplicateKey(Exception):
    pass


#: Integers with more digits than this are read as infinities (`HugeNumber`): no float can
#: hold them, and Python refuses to parse integers of more than 4300 digits.
MAX_INT_DIGITS = 300
#: Largest magnitude of an integer field: integers beyond 2**53 are not exact in float64
#: (nor interoperable in JSON, RFC 7493), and no count, size or frame of ours comes close.
MAX_INTEGER = 2**53


#: How a document of an older version becomes one of the next version, per schema:
#: ``UPGRADES[schema][v]`` takes a version-``v`` document (a dict, which it must not change) and
#: returns the same content as a version ``v + 1`` document. A change of a file format bumps
#: its ``*_VERSION`` and adds its step here, so files of every earlier version keep loading
#: (as OpenTimelineIO registers one upgrade function per schema version). Every format is
#: at its first version today: the table is empty.
Upgrade = Callable[[dict[str, Any]], dict[str, Any]]
UPGRADES: dict[str, dict[int, Upgrade]] = {}


def oldest_version(schema: str, version: int, upgrades: dict[str, dict[int, Upgrade]] | None = None
                   ) -> int:
    """The oldest version of ``schema`` that upgrades, step by step, to ``version``.

    >>> oldest_version("sakuga_render.shot", 1)
    1
    >>> oldest_version("x", 3, {"x": {1: dict, 2: dict}})
    1
    """
    steps = UPGRADES.get(schema, {}) if upgrades is None else upgrades.get(schema, {})
    oldest = version
    while oldest - 1 in steps:
        oldest -= 1
    return oldest


class HugeNumber(float):
    """An integer literal too long for any number type: an infinity that knows its digits."""

    digits: int

    def __new__(cls, text: str) -> HugeNumber:
        self = super().__new__(cls, "-inf" if text.startswith("-") else "inf")
        self.digits = len(text.lstrip("-"))
        return self


def _parse_int(text: str) -> int | float:
    if len(text) > MAX_INT_DIGITS:
        return HugeNumber(text)
    return int(text)


def load_json(path: str | Path) -> Any:
    """Read and parse a JSON file; raise a one-line `SakugaError` on any problem.

    Syntax errors name the line and column; an object with the same key twice
    is an error (JSON parsers would silently keep the last one).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SakugaError("file not found; check the path", file=path) from None
    except IsADirectoryError:
        raise SakugaError("is a folder, expected a JSON file", file=path) from None
    except UnicodeDecodeError as exc:
        raise JsonSyntaxError(
            f"not UTF-8 text (byte {exc.start}); save the file as UTF-8 JSON", file=path
        ) from None
    except OSError as exc:
        raise SakugaError(f"cannot read: {exc.strerror}", file=path) from None
    return parse_json(text, file=path)


def _no_constant(name: str) -> Any:
    raise _Constant(name)


class _Constant(Exception):
    pass


def parse_json(text: str, *, file: str | Path | None = None, constants: bool = True) -> Any:
    """Parse JSON ``text`` (from ``file``, named in the message) like `load_json`;
    ``constants=False`` also refuses ``NaN`` and ``Infinity`` (not JSON, but Python reads them)."""
    try:
        return json.loads(text, object_pairs_hook=_reject_duplicate_keys, parse_int=_parse_int,
                          parse_constant=None if constants else _no_constant)
    except _Constant as exc:
        raise JsonSyntaxError(f"holds {exc.args[0]}, which is not JSON; give a number",
                              file=file) from None
    except json.JSONDecodeError as exc:
        raise JsonSyntaxError(
            f"invalid JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}; fix the syntax there",
            file=file,
        ) from None
    except _DuplicateKey as exc:
        raise JsonSyntaxError(
            f"the key '{exc.args[0]}' appears twice in one object; keep one of them", file=file
        ) from None
    except RecursionError:
        raise JsonSyntaxError("nested too deeply to be a valid document", file=file) from None


def _describe(value: Any) -> str:
    if isinstance(value, HugeNumber):
        return f"a {value.digits}-digit number"
    text = json.dumps(value) if not isinstance(value, float) or math.isfinite(value) else str(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _is_kind(value: Any, kind: str) -> bool:
    if kind == "number":
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if kind == "integer":
        if isinstance(value, bool):
            return False
        return isinstance(value, int) or (isinstance(value, float) and value.is_integer())
    if kind == "string":
        return isinstance(value, str)
    if kind == "boolean":
        return isinstance(value, bool)
    if kind == "object":
        return isinstance(value, dict)
    if kind == "array":
        return isinstance(value, list)
    raise ValueError(kind)


class Node:
    """A value in a JSON document together with its file and JSON path."""

    def __init__(self, value: Any, file: str | Path, path: str = ""):
        self.value = value
        self.file = str(file)
        self.path = path
        self._used: set[str] = set()

    # -- errors ---------------------------------------------------------------
    def error(self, message: str, cls: type[SakugaError] = SchemaError) -> SakugaError:
        where = f"{self.path} " if self.path else ""
        return cls(f"{where}{message}", file=self.file)

    def child_path(self, key: str | int) -> str:
        if isinstance(key, int):
            return f"{self.path}[{key}]"
        return f"{self.path}.{key}" if self.path else key

    # -- typed access ---------------------------------------------------------
    def expect(self, kind: str) -> Any:
        """Return the value if it is of ``kind``, else raise naming the expected type."""
        value = self.value
        if not _is_kind(value, kind):
            raise self.error(f"is {_describe(value)}, expected {KIND_NAMES[kind]}")
        if kind in ("number", "integer") and not math.isfinite(value):
            shown = _describe(value) if isinstance(value, HugeNumber) else value
            raise self.error(f"is {shown}, expected a finite number")
        if kind == "integer":
            if abs(value) > MAX_INTEGER:
                raise self.error(f"is {_describe(value)}, expected an integer of at most "
                                 f"{MAX_INTEGER} (2**53) in size")
            return int(value)
        return value

    def has(self, key: str) -> bool:
        return isinstance(self.value, dict) and key in self.value

    def get(self, key: str, kind: str | tuple[str, ...], default: Any = _MISSING,
            *, nullable: bool = False) -> Any:
        """Read field ``key`` of this object as ``kind`` (or one of several kinds)."""
        obj = self.expect("object")
        self._used.add(key)
        if key not in obj:
            if default is _MISSING:
                kinds = (kind,) if isinstance(kind, str) else kind
                what = " or ".join(KIND_NAMES[k] for k in kinds)
                where = f"{self.path}: " if self.path else ""
                raise SchemaError(f"{where}missing field '{key}' ({what}); add it", file=self.file)
            return default
        value = obj[key]
        if value is None and nullable:
            return None
        child = Node(value, self.file, self.child_path(key))
        kinds = (kind,) if isinstance(kind, str) else kind
        for k in kinds:
            if _is_kind(value, k):
                return child.expect(k)
        what = " or ".join(KIND_NAMES[k] for k in kinds) + (" or null" if nullable else "")
        raise child.error(f"is {_describe(value)}, expected {what}")

    @overload
    def node(self, key: str, kind: str) -> Node: ...

    @overload
    def node(self, key: str, kind: str, default: Any) -> Node | None: ...

    def node(self, key: str, kind: str, default: Any = _MISSING) -> Node | None:
        """Like `get`, but return a `Node` (None when missing and ``default`` is None)."""
        value = self.get(key, kind, default)
        if value is None:
            return None
        return Node(value, self.file, self.child_path(key))

    def elements(self, key: str, default: Any = _MISSING) -> Iterator[Node]:
        """Iterate over the elements of array field ``key`` as Nodes."""
        values = self.get(key, "array", default)
        for i, value in enumerate(values or []):
            yield Node(value, self.file, f"{self.child_path(key)}[{i}]")

    def items(self) -> Iterator[Node]:
        """Iterate over the elements of this array as Nodes."""
        for i, value in enumerate(self.expect("array")):
            yield Node(value, self.file, f"{self.path}[{i}]")

    @overload
    def point(self, key: str) -> tuple[float, float]: ...

    @overload
    def point(self, key: str, default: Any) -> tuple[float, float] | None: ...

    def point(self, key: str, default: Any = _MISSING) -> tuple[float, float] | None:
        """Read ``[x, y]``: an array of two finite numbers."""
        value = self.get(key, "array", default)
        if value is None or value is default:
            return value
        node = Node(value, self.file, self.child_path(key))
        if len(value) != 2:
            raise node.error(f"is {_describe(value)}, expected [x, y] (two numbers)")
        return tuple(Node(v, self.file, f"{node.path}[{i}]").expect("number") for i, v in enumerate(value))

    def finish(self) -> None:
        """Raise on any field of this object that was never read (unknown field)."""
        obj = self.expect("object")
        for key in obj:
            if key not in self._used:
                where = f"{self.path}: " if self.path else ""
                hint = did_you_mean(key, sorted(self._used))
                raise SchemaError(
                    f"{where}unknown field '{key}'{hint or '; remove it'}", file=self.file
                )

    def header(self, schema: str, version: int) -> None:
        """Check the ``schema`` and ``version`` header of a document, upgrading an older one.

        A document of an older version that `UPGRADES` can bring up to ``version`` is
        replaced (``self.value``) by its upgraded content; any other version is refused.
        """
        name = self.get("schema", "string")
        if name != schema:
            raise Node(name, self.file, "schema").error(
                f"is '{name}', expected '{schema}' (is this the right kind of file?)"
            )
        got = self.get("version", "integer")
        oldest = oldest_version(schema, version)
        if not oldest <= got <= version:
            reads = f"version {version}" if oldest == version else f"versions {oldest} to {version}"
            fix = "; a newer sakuga_render wrote it: upgrade sakuga_render" if got > version else ""
            raise Node(got, self.file, "version").error(f"is {got}, this sakuga_render reads {reads}{fix}")
        value = self.value
        for v in range(got, version):
            value = UPGRADES[schema][v](value)
        self.value = value


def one_of(node: Node, key: str, choices: list[str] | tuple[str, ...], default: Any = _MISSING) -> Any:
    """Read a string field restricted to ``choices`` ("did you mean" on a typo)."""
    value = node.get(key, "string", default)
    if value is default and default is not _MISSING:
        return value
    if value not in choices:
        hint = did_you_mean(value, choices)
        raise Node(value, node.file, node.child_path(key)).error(
            f"is '{value}', expected one of {', '.join(choices)}{hint}"
        )
    return value
