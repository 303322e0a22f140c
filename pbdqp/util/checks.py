"""Input validation shared by the public API: clear ``ValueError`` messages, never a deep traceback."""

from __future__ import annotations

import math

import numpy as np

#: Up to this many values, finiteness is checked on Python floats (a numpy reduction costs ~1.5 µs
#: whatever its size: most of a reproduce() call's input checks).
SMALL = 32


def finite_array(name: str, value, ndim: int | tuple[int, ...] | None = None, dtype=float) -> np.ndarray:
    """Return ``value`` as a new float array after checking its number of dimensions and finiteness.

    The caller's object is never modified: a copy is returned.
    """
    try:
        arr = np.array(value, dtype=dtype, copy=True)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric array ({exc})") from None
    if ndim is not None:
        allowed = (ndim,) if isinstance(ndim, int) else ndim
        if arr.ndim not in allowed:
            raise ValueError(f"{name} must have {' or '.join(map(str, allowed))} dimensions, got shape {arr.shape}")
    if arr.size and not (all(map(math.isfinite, arr.ravel().tolist())) if arr.size <= SMALL and arr.dtype.kind in "fiub"
                         else np.isfinite(arr).all()):
        bad = int(np.size(arr) - np.count_nonzero(np.isfinite(arr)))
        raise ValueError(f"{name} contains {bad} NaN or infinite value(s)")
    return arr


def check_last_dim(name: str, arr: np.ndarray, size: int) -> None:
    """Raise a ValueError unless ``arr.shape[-1] == size``."""
    if arr.shape[-1:] != (size,):
        raise ValueError(f"{name} must end with a dimension of {size}, got shape {arr.shape}")


def instances(what: str, items) -> list:
    """``items`` as a list, with a TypeError naming ``what`` and the item where one is a class
    instead of an instance (``[JointLimits]`` for ``[JointLimits()]``)."""
    if isinstance(items, type) or not hasattr(items, "__iter__"):
        raise TypeError(f"{what} must be a list of instances, got {getattr(items, '__name__', type(items).__name__)}")
    out = list(items)
    for k, item in enumerate(out):
        if isinstance(item, type):
            raise TypeError(f"{what}[{k}] is the class {item.__name__}, not an instance of it: pass {item.__name__}(...)")
    return out
