"""Symbolic free-floating multibody dynamics of planar space manipulators (CasADi).

The names below are imported on first use (PEP 562), so that ``dynamics.errors``
and ``dynamics.robot`` load without CasADi and ``preimpact check`` starts fast.
"""

from .errors import ConfigError, ModelError, PreimpactError

_LAZY = {"Multibody": "multibody", "Base": "robot", "Link": "robot", "Robot": "robot", "load_robot": "robot",
         "planar_chain": "robot", "robot_from_dict": "robot"}

__all__ = ["Base", "ConfigError", "Link", "ModelError", "Multibody", "PreimpactError", "Robot", "load_robot",
           "planar_chain", "robot_from_dict"]


def __getattr__(name):
    if name in _LAZY:
        import importlib  # noqa: PLC0415

        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
