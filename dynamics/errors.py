"""Exceptions raised on bad input.

Every error that reaches a user is a :class:`ConfigError`: a one-line message
naming the file, the key, what was expected and what arrived. They subclass
``ValueError`` so library callers can catch them the usual way.
"""

from __future__ import annotations

import reprlib

#: Longest excerpt of a value quoted in a message, characters.
EXCERPT_CHARS = 60
#: Longest message, characters (a message is one line that a terminal can show).
MESSAGE_CHARS = 1000

_REPR = reprlib.Repr()
_REPR.maxlevel = 3
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = _REPR.maxset = _REPR.maxfrozenset = 6
_REPR.maxstring = EXCERPT_CHARS
_REPR.maxlong = 40
_REPR.maxother = EXCERPT_CHARS


def excerpt(value: object, limit: int = EXCERPT_CHARS) -> str:
    """A short, one-line ``repr`` of ``value``: long strings, big integers and deep or long
    containers are cut (``...``) without building their whole repr (an alias bomb stays cheap)."""
    r = _REPR
    if limit != EXCERPT_CHARS:
        r = reprlib.Repr()
        r.__dict__.update(_REPR.__dict__)
        r.maxstring = r.maxother = limit
    try:
        text = r.repr(value)
    except Exception:  # noqa: BLE001 - a repr that fails must not hide the real error
        text = f"<{type(value).__name__}>"
    return one_line(text, 2 * limit)


def one_line(text: str, limit: int = MESSAGE_CHARS) -> str:
    """``text`` without line breaks or control characters, cut to ``limit`` characters."""
    text = "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(text))
    return text if len(text) <= limit else text[: limit - 3] + "..."


class PreimpactError(ValueError):
    """Base class of every error the tool raises on purpose."""


class ConfigError(PreimpactError):
    """A problem or robot description that does not validate.

    Parameters
    ----------
    source : str
        File the value came from (or ``"<dict>"`` for in-memory input).
    key : str
        Dotted key path, e.g. ``robot.links[1].mass``.
    expected : str
        What a valid value looks like.
    got : object
        The value that arrived (a short excerpt of its ``repr`` is shown).
    raw : str, optional
        The text after ``KEY: `` when it is not ``expected X, got repr(Y)``.
    """

    def __init__(self, source: str, key: str, expected: str, got: object = None, *, raw: str | None = None):
        self.source = source
        self.key = key
        self.expected = expected
        self.got = got
        if raw is not None:
            msg = f"{source}: {key}: {raw}"
        else:
            msg = f"{source}: {key}: expected {expected}, got {excerpt(got)}"
        super().__init__(one_line(msg))


class SolverError(PreimpactError):
    """A computation that could not be completed (integrator, C compiler...): exit code 1, not 2."""


class ModelError(PreimpactError):
    """A request that the model cannot answer (bad link index, point off a link...)."""
