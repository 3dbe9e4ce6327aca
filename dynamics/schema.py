"""A small validating reader for nested YAML mappings.

One :class:`Node` wraps a mapping (or a value) together with the file it came
from and its dotted key path, so every check can raise a :class:`ConfigError`
that names all three. Each accessor consumes its key; :meth:`Node.done` then
rejects whatever is left, which is how unknown keys are caught.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Iterator

import yaml

from .errors import ConfigError

_MISSING = object()


def load_yaml(path: str | Path) -> "Node":
    """Read a YAML file into a :class:`Node`, turning I/O and syntax errors into ConfigError."""
    path = Path(path)
    src = str(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(src, "<file>", "a readable YAML file",
                          raw=f"expected a readable YAML file, got {exc.strerror or 'an unreadable file'}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None)
        why = f" ({problem})" if problem else ""
        raise ConfigError(src, "<file>", "valid YAML", raw=f"expected valid YAML, got a YAML syntax error{where}{why}") from None
    return Node(data, src, "", base_dir=path.parent)


class Node:
    """A value at ``key`` inside ``source``, with typed, validating accessors."""

    def __init__(self, value: Any, source: str, key: str, base_dir: Path | None = None):
        self.value = value
        self.source = source
        self.key = key
        self.base_dir = base_dir if base_dir is not None else Path(".")
        self._used: set[str] = set()

    # ------------------------------------------------------------------ helpers
    def _child_key(self, name: str | int) -> str:
        if isinstance(name, int):
            return f"{self.key}[{name}]"
        return f"{self.key}.{name}" if self.key else name

    def error(self, expected: str, got: Any = _MISSING, *, key: str | None = None) -> ConfigError:
        k = key if key is not None else (self.key or "<root>")
        if got is _MISSING:
            got = self.value
        return ConfigError(self.source, k, expected, got)

    def mapping(self) -> "Node":
        if not isinstance(self.value, dict):
            raise self.error("a mapping")
        return self

    def has(self, name: str) -> bool:
        return isinstance(self.value, dict) and name in self.value

    def child(self, name: str, default: Any = _MISSING) -> "Node":
        """The sub-node ``name``; missing keys raise unless a default is given."""
        self.mapping()
        self._used.add(name)
        if name not in self.value:
            if default is _MISSING:
                raise ConfigError(self.source, self._child_key(name), "this required key",
                                  raw="expected this required key, got nothing (missing required key)")
            return Node(default, self.source, self._child_key(name), self.base_dir)
        return Node(self.value[name], self.source, self._child_key(name), self.base_dir)

    def optional(self, name: str) -> "Node | None":
        self.mapping()
        self._used.add(name)
        if name not in self.value or self.value[name] is None:
            return None
        return Node(self.value[name], self.source, self._child_key(name), self.base_dir)

    def items(self) -> Iterator["Node"]:
        if not isinstance(self.value, list):
            raise self.error("a list")
        for i, v in enumerate(self.value):
            yield Node(v, self.source, self._child_key(i), self.base_dir)

    def done(self) -> None:
        """Reject keys that no accessor consumed."""
        if not isinstance(self.value, dict):
            return
        extra = [k for k in self.value if k not in self._used]
        if extra:
            known = ", ".join(sorted(self._used)) or "none"
            raise ConfigError(self.source, self._child_key(str(extra[0])), f"one of the known keys ({known})",
                              raw=f"expected one of the known keys here ({known}), got unknown key {extra[0]!r}")

    # ------------------------------------------------------------- scalar types
    def number(self, *, unit: str, positive: bool = False, nonneg: bool = False,
               lo: float | None = None, hi: float | None = None) -> float:
        v = self.value
        if isinstance(v, str):
            # "30 kg": units are fixed by the key, never written in the value.
            raise self.error(f"a bare number in {unit} (the unit is implied by the key, not written)")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
            raise self.error(f"a finite number in {unit}")
        v = float(v)
        if positive and not v > 0:
            raise self.error(f"a positive number in {unit}")
        if nonneg and v < 0:
            raise self.error(f"a non-negative number in {unit}")
        if lo is not None and v < lo:
            raise self.error(f"a number >= {lo:g} {unit}")
        if hi is not None and v > hi:
            raise self.error(f"a number <= {hi:g} {unit}")
        return v

    def integer(self, *, lo: int | None = None, hi: int | None = None) -> int:
        v = self.value
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.error("an integer")
        if lo is not None and v < lo:
            raise self.error(f"an integer >= {lo}")
        if hi is not None and v > hi:
            raise self.error(f"an integer <= {hi}")
        return v

    def boolean(self) -> bool:
        if not isinstance(self.value, bool):
            raise self.error("true or false")
        return self.value

    def string(self, choices: tuple[str, ...] | None = None) -> str:
        if not isinstance(self.value, str):
            raise self.error("a string" if choices is None else "one of " + ", ".join(choices))
        if choices is not None and self.value not in choices:
            raise self.error("one of " + ", ".join(choices))
        return self.value

    def vector(self, n: int, *, unit: str) -> tuple[float, ...]:
        v = self.value
        if not isinstance(v, list) or len(v) != n or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(float(x)) for x in v
        ):
            raise self.error(f"a list of {n} finite numbers in {unit}")
        return tuple(float(x) for x in v)

    def number_list(self, *, unit: str, length: int | None = None) -> tuple[float, ...]:
        v = self.value
        if not isinstance(v, list) or (length is not None and len(v) != length) or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(float(x)) for x in v
        ):
            n = f"{length} " if length is not None else ""
            raise self.error(f"a list of {n}finite numbers in {unit}")
        return tuple(float(x) for x in v)
