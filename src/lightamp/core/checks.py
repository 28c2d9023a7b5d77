"""Input checks shared by every layer: a clear ``ValueError`` naming the item and field."""

from __future__ import annotations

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
