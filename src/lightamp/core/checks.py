"""Input checks shared by every layer: a clear ``ValueError`` naming the item and field."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray


def finite_vector(value: ArrayLike, n: int, item: str, field: str) -> NDArray[np.float64]:
    """``value`` as a new float64 array of ``n`` finite numbers.

    Raises ``ValueError("{item}: {field} must be ...")`` for anything else.
    """
    try:
        v = np.array(value, dtype=np.float64).reshape(n)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{item}: {field} must be {n} numbers, got {value!r}") from exc
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{item}: {field} must be finite, got {tuple(v.tolist())}")
    return v


def naming_path(exc: OSError, path: object) -> OSError:
    """``exc`` with ``path`` as its file name if it has none (a full disk fails a
    ``write`` that names no file): the error then says which file could not be written."""
    if exc.filename:
        return exc
    named = OSError(exc.errno, exc.strerror or str(exc), str(path))
    named.__cause__ = exc
    return named


def unit_vector(value: ArrayLike, n: int, item: str, field: str, *, what: str = "direction",
                min_norm: float = 1e-12) -> NDArray[np.float64]:
    """``value`` (``n`` finite numbers) scaled to unit length without overflow or
    underflow: ``(1e300, 0, 1e300)`` is a direction like any other. ``ValueError``
    naming ``field`` if it is not finite, or shorter than ``min_norm``."""
    v = finite_vector(value, n, item, field)
    m = float(np.max(np.abs(v))) if n else 0.0
    if m > 0.0:
        w = v / m
        norm_w = math.sqrt(float(w @ w))
        if m * norm_w >= min_norm:
            return w / norm_w
    raise ValueError(f"{item}: {field} must be a non-zero {what}, got {tuple(v.tolist())}")


def number(value: object, item: str, field: str) -> float:
    """``value`` as a float; ``ValueError`` naming ``field`` for anything that is not a
    real number (a string, ``None``). Range checks are the caller's."""
    if isinstance(value, str | bytes) or value is None:
        raise ValueError(f"{item}: {field} must be a number, got {value!r}")
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{item}: {field} must be a number, got {value!r}") from None
