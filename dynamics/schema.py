"""The input layer: reading files safely and validating nested mappings.

:func:`read_text` reads a file's bytes (bounded size, regular files only) and
decodes them as UTF-8; :func:`load_yaml` parses them with a YAML 1.2 loader
(ruamel.yaml, safe mode) that bounds nesting depth and alias expansion and
rejects duplicate keys; :func:`load_json` does the same for JSON inputs (plan
results). Every failure is one :class:`ConfigError` line naming the file.

One :class:`Node` wraps a mapping (or a value) together with the file it came
from and its dotted key path, so every check can raise a :class:`ConfigError`
that names all three. Each accessor consumes its key; :meth:`Node.done` then
rejects whatever is left, which is how unknown keys are caught.

Numbers are checked against :data:`RANGES`, one table of physically sane
limits per kind of quantity (documented once, in README.md, "Input files").

YAML 1.2 decisions (README.md): ``1e308`` and ``1e-10`` are numbers; ``1:30``
is a string (YAML 1.2 has no base-60 numbers); ``yes``/``no`` are strings;
hexadecimal, octal and binary integers (``0x1e``, ``0o17``, ``0b101``) and
digit separators (``1_000``) are valid YAML 1.2 core-schema integers but are
rejected here with a message saying so: a physical quantity is written in
decimal. A ``%YAML 1.1`` directive is rejected (it would bring base-60 numbers
and ``yes`` booleans back).
"""

from __future__ import annotations

import json
import math
import os
import re
import stat
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

from .errors import ConfigError, excerpt, one_line

_MISSING = object()

#: Largest YAML input file, bytes (problem and robot files are a few kB; the pure-Python
#: parser reads this much in 2-4 s).
MAX_YAML_BYTES = 128 << 10
#: Largest JSON input file (plan results hold the approach trajectory), bytes.
MAX_JSON_BYTES = 64 << 20
#: Deepest nesting of mappings and lists in a YAML or JSON file.
MAX_DEPTH = 64
#: Most values (mapping entries and list items) in a file after expanding its aliases.
MAX_VALUES = 200_000
#: Longest numeric literal read as a number, digits.
MAX_DIGITS = 100


# ---------------------------------------------------------------------- ranges
@dataclass(frozen=True)
class Quantity:
    """A kind of number in an input file: its unit and the closed range a sane value lies in."""

    unit: str
    lo: float
    hi: float
    what: str
    """Where the kind is used (README.md's table)."""
    tiny: float = 1e-9
    """Smallest value of a key that must be positive (a 1e-300 impulse is no impulse: it would
    only turn into inf and NaN downstream)."""


#: Physically sane ranges, one per kind of quantity. A value outside names its range in the error.
#: Keys that need a positive (or non-negative) value tighten the lower bound at the call site.
RANGES: dict[str, Quantity] = {
    "mass": Quantity("kg", 1e-3, 1e7, "link, base and target masses"),
    "inertia": Quantity("kg m^2", 1e-9, 1e10, "inertias about the CM (each tensor entry in absolute value)"),
    "length": Quantity("m", 1e-4, 100.0, "link lengths and joint distances"),
    "body_offset": Quantity("m", -100.0, 100.0,
                            "distances on a body: CM, CM offset, joint-1 mount, points on a link, contact "
                            "segment, target face depth, guideline tolerances in m"),
    "position": Quantity("m", -1e4, 1e4, "inertial positions: base, target point, base box, target CM"),
    "velocity": Quantity("m/s", -100.0, 100.0,
                         "base and target velocities, approach speed, base-jump bounds"),
    "angle": Quantity("deg", -360.0, 360.0,
                      "attitudes, joint angles and joint limits, impact angles, angle tolerances"),
    "rate": Quantity("deg/s", -3600.0, 3600.0, "base and joint rates, rate limits"),
    "rate_rad": Quantity("rad/s", -100.0, 100.0,
                         "rates in rad/s: simulation v0 entries (m/s for the base position), "
                         "base-rate-jump bounds, friction eps and Stribeck velocity"),
    "torque": Quantity("N m", -1e6, 1e6, "joint and wheel torque limits, friction torques"),
    "force": Quantity("N", -1e7, 1e7, "thruster limits, impact forces"),
    "impulse": Quantity("N s", -1e6, 1e6, "impact impulses, thruster impulses"),
    "torque_impulse": Quantity("N m s", -1e6, 1e6, "joint and wheel torque impulses"),
    "duration": Quantity("s", 1e-6, 1e4, "impact and pulse durations, glide time"),
    "time": Quantity("s", 0.0, 1e6, "horizon times, start times, end times, output steps"),
    "gain": Quantity("-", 0.0, 1e12,
                     "controller gains (kp N m/rad, kd and damping N m s/rad, wn rad/s, zeta), "
                     "friction and contact coefficients (viscous, sigma0, sigma1, stiffness, damping)"),
    "ratio": Quantity("-", -1e6, 1e6,
                      "dimensionless numbers: Omega~ bounds, C_ID values, model error, contact exponent, "
                      "friction compensation"),
    "weight": Quantity("-", 0.0, 1e12, "objective and guideline weights"),
    "tolerance": Quantity("-", 0.0, 1.0, "solver and integrator tolerances (relative or absolute)", tiny=1e-16),
}


def _fmt(x: float) -> str:
    return f"{x:g}"


#: Range of a number read without a kind: finite and at most this in absolute value.
ANY_BOUND = 1e12


def range_text(kind: str | None, *, positive: bool = False, nonneg: bool = False,
               lo: float | None = None, hi: float | None = None) -> tuple[str, float, float]:
    """The closed interval ``[lo, hi]`` of ``kind`` tightened by the call's options, as text and bounds."""
    q = RANGES.get(kind) if kind is not None else None
    low, high = (q.lo, q.hi) if q is not None else (-ANY_BOUND, ANY_BOUND)
    if positive and low <= 0.0:
        low = q.tiny if q is not None else 1e-9
    if nonneg and low < 0.0:
        low = 0.0
    if lo is not None and lo >= low:
        low = lo
    if hi is not None and hi < high:
        high = hi
    return f"[{_fmt(low)}, {_fmt(high)}]", low, high


# ---------------------------------------------------------------------- reading files
class Literal(str):
    """A scalar that YAML 1.2 reads as a number but preimpact does not take as one (``0x1e``, a
    100-digit integer): kept as its text, with the reason, for the key's error message."""

    why: str = ""

    def __new__(cls, text: str, why: str):
        obj = super().__new__(cls, text)
        obj.why = why
        return obj


def _file_error(src: str, expected: str, got: str) -> ConfigError:
    return ConfigError(src, "<file>", expected, raw=f"expected {expected}, got {got}")


def read_text(path: str | Path, *, what: str = "a readable YAML file", limit: int = MAX_YAML_BYTES) -> str:
    """The text of ``path``: at most ``limit`` bytes of a regular file, decoded as UTF-8.

    Raises
    ------
    ConfigError
        (key ``<file>``) for a missing, unreadable, special, oversized, binary or non-UTF-8 file.
    """
    src = str(path)
    try:
        st = os.stat(path)
        kind = "a directory" if stat.S_ISDIR(st.st_mode) else \
            None if stat.S_ISREG(st.st_mode) else "a special file (device, pipe or socket)"
        if kind is None:
            with open(path, "rb") as fh:
                data = fh.read(limit + 1)
    except FileNotFoundError:
        raise _file_error(src, what, "no such file") from None
    except OSError as exc:
        raise _file_error(src, what, f"an unreadable file ({exc.strerror or type(exc).__name__})") from None
    except ValueError as exc:  # an embedded NUL in the path
        raise _file_error(src, what, f"an invalid path ({exc})") from None
    if kind is not None:
        raise _file_error(src, what, kind)
    if len(data) > limit:
        raise _file_error(src, f"a file of at most {limit // 1024} KiB", f"a larger file ({st.st_size} bytes)")
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise _file_error(src, "UTF-8 text", "a UTF-16 file (byte-order mark); save it as UTF-8")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise _file_error(src, "UTF-8 text", f"byte 0x{data[exc.start]:02x} at line {line} that is not UTF-8 "
                                             "(a binary file, or text in another encoding?)") from None
    nul = text.find("\x00")
    if nul >= 0:
        line = text.count("\n", 0, nul) + 1
        raise _file_error(src, "UTF-8 text", f"a NUL byte at line {line} (a binary or UTF-16 file?)")
    return text


_DECIMAL_INT = re.compile(r"[-+]?[0-9]+")
_DECIMAL_FLOAT = re.compile(r"[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?")
_SPECIAL_FLOAT = {".inf": math.inf, "+.inf": math.inf, "-.inf": -math.inf, ".nan": math.nan}


_CONSTRUCTOR: list = []


def _yaml_loader():
    """A ruamel.yaml safe loader whose numbers are decimal only (see the module docstring)."""
    from ruamel.yaml import YAML  # noqa: PLC0415 - only file readers need it

    y = YAML(typ="safe", pure=True)
    y.Constructor = _constructor_class()
    y.allow_duplicate_keys = True  # reported by _check_nodes with the key path and both lines
    y.max_depth = MAX_DEPTH + 1  # the composer counts the innermost scalar as one more level
    return y


def _constructor_class():
    if _CONSTRUCTOR:
        return _CONSTRUCTOR[0]
    from ruamel.yaml.constructor import SafeConstructor  # noqa: PLC0415

    class _Constructor(SafeConstructor):
        def construct_yaml_int(self, node):
            text = str(node.value)
            if not _DECIMAL_INT.fullmatch(text):
                low = text.lower().lstrip("+-")
                kind = ("a hexadecimal integer" if low.startswith("0x") else
                        "an octal integer" if low.startswith("0o") else
                        "a binary integer" if low.startswith("0b") else
                        "an integer with digit separators" if "_" in text else "a non-decimal integer")
                return Literal(text, f"{kind}; write numbers in decimal")
            if len(text) > MAX_DIGITS:
                return Literal(text, f"an integer of {len(text.lstrip('+-'))} digits")
            return int(text)

        def construct_yaml_float(self, node):
            text = str(node.value)
            low = text.lower()
            if low in _SPECIAL_FLOAT:
                return _SPECIAL_FLOAT[low]
            if not _DECIMAL_FLOAT.fullmatch(text):
                return Literal(text, "a number with digit separators; write numbers in decimal"
                               if "_" in text else "not a decimal number")
            if len(text) > MAX_DIGITS + 10:
                return Literal(text, f"a number of {len(text)} characters")
            return float(text)

        def construct_yaml_timestamp(self, node, values=None):
            return str(node.value)  # a date is not a number; keep its text for the message

    _Constructor.add_constructor("tag:yaml.org,2002:int", _Constructor.construct_yaml_int)
    _Constructor.add_constructor("tag:yaml.org,2002:float", _Constructor.construct_yaml_float)
    _Constructor.add_constructor("tag:yaml.org,2002:timestamp", _Constructor.construct_yaml_timestamp)
    _CONSTRUCTOR.append(_Constructor)
    return _Constructor


_DIRECTIVE = re.compile(r"^%YAML[ \t]+(\S+)", re.MULTILINE)


def _check_flow_depth(src: str, text: str) -> None:
    """Bound the nesting of flow collections (``[[[...``) before parsing: the scanner's work grows
    with the square of their depth. Quoted strings and comments are skipped; an unbalanced bracket
    in a plain scalar can only over-count, and only an absurd count is rejected."""
    depth = 0
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if c in "[{":
            depth += 1
            if depth > MAX_DEPTH:
                raise _file_error(src, f"mappings and lists nested at most {MAX_DEPTH} deep",
                                  f"deeper nesting at line {text.count(chr(10), 0, i) + 1}")
        elif c in "]}":
            depth = max(0, depth - 1)
        elif c == "#" and (i == 0 or text[i - 1] in " \t\n"):
            j = text.find("\n", i)
            i = n if j < 0 else j
            continue
        elif c in "'\"" and (i == 0 or text[i - 1] in " \t\n[{,:-"):
            j = i + 1
            while j < n and text[j] != c:
                j += 2 if c == '"' and text[j] == "\\" else 1
            i = j + 1
            continue
        i += 1


def _check_version(src: str, text: str) -> None:
    """Reject a ``%YAML 1.1`` directive: it would bring base-60 numbers and ``yes`` booleans back."""
    m = _DIRECTIVE.search(text)
    if m is not None and m.group(1) != "1.2":
        raise _file_error(src, "YAML 1.2 (no %YAML directive needed)", f"a %YAML {excerpt(m.group(1), 20)[1:-1]} "
                          f"directive at line {text.count(chr(10), 0, m.start()) + 1}")


def _key_text(name: Any) -> str:
    if isinstance(name, str) and len(name) <= 40 and re.fullmatch(r"[A-Za-z0-9_\-]+", name):
        return name
    return excerpt(name, 40)


def _join(key: str, name: Any) -> str:
    if isinstance(name, int) and not isinstance(name, bool):
        return f"{key}[{name}]"
    return f"{key}.{_key_text(name)}" if key else _key_text(name)


def _check_nodes(src: str, root) -> None:
    """Reject duplicate keys (naming the key path and both lines), recursive aliases, and alias
    expansion beyond :data:`MAX_VALUES` values; the work is linear in the composed (unexpanded) graph."""
    from ruamel.yaml.nodes import MappingNode, ScalarNode, SequenceNode  # noqa: PLC0415

    sizes: dict[int, int] = {}
    active: set[int] = set()

    def walk(node, key: str) -> int:
        nid = id(node)
        if nid in sizes:
            return sizes[nid]
        if nid in active:
            raise ConfigError(src, key or "<root>", "a value, not a recursive alias",
                              raw=f"expected a value, got a recursive alias at line {node.start_mark.line + 1}")
        active.add(nid)
        total = 1
        if isinstance(node, MappingNode):
            seen: dict[Any, int] = {}
            for k, v in node.value:
                if isinstance(k, ScalarNode):
                    if k.tag == "tag:yaml.org,2002:merge":
                        total += walk(v, key)
                        continue
                    name = k.value
                    line = k.start_mark.line + 1
                    if name in seen:
                        raise ConfigError(src, _join(key, name), "each key once in a mapping",
                                          raw=f"expected each key once in a mapping, got {excerpt(name, 40)} "
                                              f"again at line {line} (first at line {seen[name]})")
                    seen[name] = line
                    total += walk(v, _join(key, name))
                else:
                    total += walk(k, key) + walk(v, key)
                if total > MAX_VALUES:
                    break
        elif isinstance(node, SequenceNode):
            for i, v in enumerate(node.value):
                total += walk(v, _join(key, i))
                if total > MAX_VALUES:
                    break
        active.discard(nid)
        if total > MAX_VALUES:
            raise ConfigError(src, key or "<root>", f"at most {MAX_VALUES} values",
                              raw=f"expected at most {MAX_VALUES} values after expanding aliases, got more "
                                  f"(from line {node.start_mark.line + 1}; an alias bomb?)")
        sizes[nid] = total
        return total

    walk(root, "")


def parse_yaml(text: str, src: str) -> Any:
    """Parse YAML 1.2 ``text`` (from ``src``) into Python values under this module's bounds."""
    from ruamel.yaml.composer import MaxDepthExceededError  # noqa: PLC0415
    from ruamel.yaml.error import MarkedYAMLError, YAMLError  # noqa: PLC0415

    _check_version(src, text)
    _check_flow_depth(src, text)
    try:
        y = _yaml_loader()
        with warnings.catch_warnings():
            # YAML 1.2 lets an anchor be redefined (the latest wins): no warning on stderr
            warnings.simplefilter("ignore")
            node = y.compose(text)
            if node is None:
                return None
            _check_nodes(src, node)
            return y.constructor.construct_document(node)
    except MaxDepthExceededError as exc:
        line = exc.problem_mark.line + 1 if exc.problem_mark is not None else "?"
        raise _file_error(src, f"mappings and lists nested at most {MAX_DEPTH} deep",
                          f"deeper nesting at line {line}") from None
    except MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        why = f" ({one_line(exc.problem, 120)})" if exc.problem else ""
        raise _file_error(src, "valid YAML", f"a YAML syntax error{where}{why}") from None
    except YAMLError as exc:
        raise _file_error(src, "valid YAML", f"a YAML error ({one_line(str(exc), 120)})") from None
    except RecursionError:
        raise _file_error(src, f"mappings and lists nested at most {MAX_DEPTH} deep", "deeper nesting") from None


def load_yaml(path: str | Path) -> "Node":
    """Read a YAML 1.2 file into a :class:`Node` (see the module docstring for the bounds)."""
    path = Path(path)
    src = str(path)
    data = parse_yaml(read_text(path), src)
    return Node(data, src, "", base_dir=path.parent)


def load_json(path: str | Path, *, what: str = "a readable JSON file") -> "Node":
    """Read a JSON file into a :class:`Node`: bounded size and depth, UTF-8, one-line errors."""
    path = Path(path)
    src = str(path)
    text = read_text(path, what=what, limit=MAX_JSON_BYTES)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise _file_error(src, "valid JSON", f"a JSON syntax error at line {exc.lineno}, column {exc.colno} "
                                             f"({exc.msg})") from None
    except RecursionError:
        raise _file_error(src, f"JSON nested at most {MAX_DEPTH} deep", "deeper nesting") from None
    except ValueError as exc:  # e.g. an integer beyond Python's digit limit
        raise _file_error(src, "valid JSON", f"an unreadable value ({one_line(str(exc), 120)})") from None
    depth, stack = 0, [(data, 1)]
    while stack:
        value, d = stack.pop()
        depth = max(depth, d)
        if depth > MAX_DEPTH:
            raise _file_error(src, f"JSON nested at most {MAX_DEPTH} deep", "deeper nesting")
        if isinstance(value, dict):
            stack.extend((v, d + 1) for v in value.values())
        elif isinstance(value, list):
            stack.extend((v, d + 1) for v in value if isinstance(v, (dict, list)))
    return Node(data, src, "", base_dir=path.parent)


# ---------------------------------------------------------------------- nodes
def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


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
        return _join(self.key, name)

    def error(self, expected: str, got: Any = _MISSING, *, key: str | None = None) -> ConfigError:
        k = key if key is not None else (self.key or "<root>")
        if got is _MISSING:
            got = self.value
        if isinstance(got, Literal):
            return ConfigError(self.source, k, expected, raw=f"expected {expected}, got {excerpt(got)} ({got.why})")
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

    def unused(self) -> list:
        """Keys that no accessor consumed (in file order)."""
        return [k for k in self.value if k not in self._used] if isinstance(self.value, dict) else []

    def done(self) -> None:
        """Reject keys that no accessor consumed."""
        extra = self.unused()
        if extra:
            known = ", ".join(sorted(self._used)) or "none"
            raise ConfigError(self.source, self._child_key(extra[0]), f"one of the known keys ({known})",
                              raw=f"expected one of the known keys here ({known}), got unknown key "
                                  f"{excerpt(extra[0], 40)}")

    def reject(self, name: str, why: str) -> None:
        """Raise when ``name`` is present: a key that does not apply here (``why`` says why)."""
        if self.has(name) and self.value[name] is not None:
            self._used.add(name)
            raise ConfigError(self.source, self._child_key(name), f"no {name} {why}",
                              raw=f"expected no {name} key {why}, got {excerpt(self.value[name])}")

    # ------------------------------------------------------------- scalar types
    def _not_a_number(self, expected: str, v: Any) -> ConfigError:
        if isinstance(v, Literal):
            return self.error(expected)
        if isinstance(v, str):
            text = v.strip()
            if re.fullmatch(r"[-+]?\d+(:[0-5]?\d)+(\.\d*)?", text):
                return ConfigError(self.source, self.key or "<root>", expected,
                                   raw=f"expected {expected}, got {excerpt(v)} (a string: YAML 1.2 has no "
                                       "base-60 numbers)")
            if re.fullmatch(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?\s*[A-Za-z][A-Za-z/^*.\s0-9-]*", text):
                # "30 kg": units are fixed by the key, never written in the value.
                return self.error(f"{expected} (a bare number: the unit is implied by the key, not written)")
        return self.error(expected)

    def number(self, kind: str | None = None, *, unit: str | None = None, positive: bool = False,
               nonneg: bool = False, lo: float | None = None, hi: float | None = None) -> float:
        """A finite number of ``kind`` (a key of :data:`RANGES`) inside its range, tightened by
        ``positive``, ``nonneg``, ``lo`` and ``hi``. Without ``kind`` only finiteness, the options
        and the widest range (1e12 in absolute value) apply; ``unit`` names the unit in messages."""
        v = self.value
        if kind is not None and kind not in RANGES:
            raise KeyError(f"unknown quantity kind {kind!r}")
        u = unit or (RANGES[kind].unit if kind is not None else "")
        interval, low, high = range_text(kind, positive=positive, nonneg=nonneg, lo=lo, hi=hi)
        u = "" if u == "-" else u
        expected = f"a number in {interval} {u}".rstrip()
        if not _is_number(v):
            raise self._not_a_number(expected, v)
        try:
            x = float(v)
        except OverflowError:
            x = math.copysign(math.inf, v)
        if not math.isfinite(x):
            raise self.error(f"a finite number in {interval} {u}".rstrip())
        if x < low or x > high:
            raise self.error(expected)
        return x

    def integer(self, *, lo: int | None = None, hi: int | None = None) -> int:
        v = self.value
        if isinstance(v, bool) or not isinstance(v, int):
            what = "an integer" if lo is None and hi is None else \
                f"an integer in [{lo if lo is not None else '-inf'}, {hi if hi is not None else 'inf'}]"
            if isinstance(v, float) and math.isfinite(v) and v == int(v):
                raise self.error(f"{what} (written without a decimal point)")
            raise self._not_a_number(what, v)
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
        if not isinstance(self.value, str) or isinstance(self.value, Literal):
            raise self.error("a string" if choices is None else "one of " + ", ".join(choices))
        if choices is not None and self.value not in choices:
            raise self.error("one of " + ", ".join(choices))
        return self.value

    def _numbers(self, length: int | None, kind: str | None, unit: str | None, **kw) -> tuple[float, ...]:
        v = self.value
        u = unit or (RANGES[kind].unit if kind in RANGES else "")
        n = f"{length} " if length is not None else ""
        if not isinstance(v, list) or (length is not None and len(v) != length) or not all(
                _is_number(x) and math.isfinite(_safe_float(x)) for x in v):
            raise self.error(f"a list of {n}finite numbers in {u}".rstrip())
        return tuple(Node(x, self.source, self._child_key(i)).number(kind, unit=unit, **kw) for i, x in enumerate(v))

    def vector(self, n: int, kind: str | None = None, *, unit: str | None = None, **kw) -> tuple[float, ...]:
        """``n`` finite numbers, each checked as :meth:`number` (an entry out of range names ``key[i]``)."""
        return self._numbers(n, kind, unit, **kw)

    def number_list(self, kind: str | None = None, *, unit: str | None = None, length: int | None = None,
                    **kw) -> tuple[float, ...]:
        return self._numbers(length, kind, unit, **kw)


def _safe_float(x) -> float:
    try:
        return float(x)
    except OverflowError:
        return math.inf
