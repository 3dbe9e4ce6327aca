"""The one owner of everything built per robot structure in this process.

Functions, NLP solvers, closed loops and integrators are expensive to build and cheap to
call, so each is built once per *structure* (what its graph depends on: the robot's
``structure_key()``, the joint modes, the guidelines imposed...) and kept here. A robot's
numbers are inputs of what is stored, never part of the key, so a new mass reuses the
entry. The compiled C libraries behind them live on disk (:mod:`dynamics.codegen`,
``$PREIMPACT_CACHE``); this store only keeps the loaded objects.

Usage::

    from dynamics.store import STORE
    solver = STORE.get("pose_nlp", key, lambda: build_pose_nlp(...))
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Hashable
from typing import Any, TypeVar

T = TypeVar("T")


class ModelStore:
    """A keyed registry of built objects: ``get(kind, key, build)`` builds on first use."""

    def __init__(self) -> None:
        self._items: dict[tuple[str, Hashable], Any] = {}
        self._build_s: dict[tuple[str, Hashable], float] = {}
        self._hits: dict[str, int] = {}
        self._lock = threading.RLock()

    def get(self, kind: str, key: Hashable, build: Callable[[], T]) -> T:
        """The object stored under (``kind``, ``key``), built by ``build()`` if absent.

        ``kind`` names what is stored (``"multibody"``, ``"pose_nlp"``, ``"approach_solver"``,
        ``"closed_loop"``...); ``key`` must hold everything the built graph depends on.
        """
        k = (kind, key)
        with self._lock:
            if k in self._items:
                self._hits[kind] = self._hits.get(kind, 0) + 1
                return self._items[k]
        t0 = time.perf_counter()
        obj = build()
        with self._lock:
            # another thread may have built the same entry meanwhile: keep the first
            if k not in self._items:
                self._items[k] = obj
                self._build_s[k] = time.perf_counter() - t0
            return self._items[k]

    def has(self, kind: str, key: Hashable) -> bool:
        """Whether (``kind``, ``key``) is built already."""
        return (kind, key) in self._items

    def clear(self, kind: str | None = None) -> int:
        """Forget every entry (or those of one ``kind``); returns how many were dropped.
        The disk cache is untouched (``preimpact cache clear`` empties it)."""
        with self._lock:
            keys = [k for k in self._items if kind is None or k[0] == kind]
            for k in keys:
                del self._items[k]
                self._build_s.pop(k, None)
            if kind is None:
                self._hits.clear()
            else:
                self._hits.pop(kind, None)
            return len(keys)

    def info(self) -> dict[str, dict]:
        """Per kind: number of entries, reuse count and total build time (s)."""
        out: dict[str, dict] = {}
        with self._lock:
            for (kind, _), t in self._build_s.items():
                row = out.setdefault(kind, {"entries": 0, "hits": 0, "build_s": 0.0})
                row["entries"] += 1
                row["build_s"] += t
            for kind, h in self._hits.items():
                out.setdefault(kind, {"entries": 0, "hits": 0, "build_s": 0.0})["hits"] = h
        return out

    def __len__(self) -> int:
        return len(self._items)


#: The process-wide store every module uses.
STORE = ModelStore()
