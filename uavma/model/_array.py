"""Array-namespace helpers shared by the array-API modules (physics, projection, reward)."""

from __future__ import annotations

from typing import Any

import numpy as np
from array_api_compat import array_namespace

__all__ = ["NUMPY", "namespace", "const", "component", "stack_last"]

#: array_api_compat's NumPy namespace (what ``array_namespace(ndarray)`` returns).
NUMPY = array_namespace(np.zeros(1))


def namespace(xp: Any, *arrays: Any) -> Any:
    """``xp`` if given, else the namespace of ``arrays`` (the lookup costs ~2 us; hot loops pass xp)."""
    return xp if xp is not None else array_namespace(*arrays)


def const(xp: Any, value: np.ndarray, like: Any = None) -> Any:
    """A NumPy constant in the namespace of the computation (and ``like``'s dtype), copied only when needed."""
    if xp is NUMPY:
        return value
    return xp.asarray(value, dtype=like.dtype) if like is not None else xp.asarray(value)


def component(a: Any, k: int) -> Any:
    """``a[..., k]``, but for one sample (``a`` 1-D) a NumPy scalar instead of a 0-d array: the same
    numbers, and each later operation on it costs ~0.06 us instead of a ufunc call's ~1 us (the
    single environment's hot path).  Batched arrays and torch tensors are returned as ``a[..., k]``."""
    return a[..., k][()]


def stack_last(parts: list[Any], xp: Any) -> Any:
    """``xp.stack(parts, axis=-1)``; for one sample (NumPy scalars from :func:`component`) the same
    array built in one call, since ``np.stack`` turns each scalar into an array first (≈ 2 µs per
    part)."""
    if xp is NUMPY and np.ndim(parts[0]) == 0:
        return np.array(parts)
    return xp.stack(parts, axis=-1)
