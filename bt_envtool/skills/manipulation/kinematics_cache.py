"""Results computed once per kinematics object (sphere models, body pieces, mounted pairs,
single-joint sweeps), keyed by a tuple and dropped with the kinematics object.

Thread-safe; a kinematics object that cannot be weakly referenced is simply not cached.
"""

from __future__ import annotations

import contextlib
import threading
import weakref
from typing import Any

_CACHE_LOCK = threading.Lock()
_CACHE: weakref.WeakKeyDictionary[Any, dict[tuple[Any, ...], Any]] = weakref.WeakKeyDictionary()


def cache_get(kinematics: object, key: tuple[Any, ...]) -> Any:
    with _CACHE_LOCK:
        try:
            return _CACHE.get(kinematics, {}).get(key)
        except TypeError:  # not weak-referenceable: no caching
            return None


def cache_put(kinematics: object, key: tuple[Any, ...], value: Any) -> None:
    with _CACHE_LOCK, contextlib.suppress(TypeError):  # not weak-referenceable: no caching
        _CACHE.setdefault(kinematics, {})[key] = value
