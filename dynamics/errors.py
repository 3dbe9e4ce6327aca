"""Exceptions raised on bad input.

Every error that reaches a user is a :class:`ConfigError`: a one-line message
naming the file, the key, what was expected and what arrived. They subclass
``ValueError`` so library callers can catch them the usual way.
"""

from __future__ import annotations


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
        The value that arrived (its ``repr`` is shown).
    """

    def __init__(self, source: str, key: str, expected: str, got: object = None, *, raw: str | None = None):
        self.source = source
        self.key = key
        self.expected = expected
        self.got = got
        if raw is not None:
            msg = f"{source}: {key}: {raw}"
        else:
            msg = f"{source}: {key}: expected {expected}, got {got!r}"
        super().__init__(msg)


class SolverError(PreimpactError):
    """A computation that could not be completed (integrator, C compiler...): exit code 1, not 2."""


class ModelError(PreimpactError):
    """A request that the model cannot answer (bad link index, point off a link...)."""
