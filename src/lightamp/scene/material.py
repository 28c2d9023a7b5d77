"""Surface materials in OpenGL 2.1 fixed-function terms (``glMaterial``)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..core.checks import finite_vector

RGB = tuple[float, float, float]


def _rgb(value: Any, fieldname: str) -> RGB:
    v = finite_vector(value, 3, "material", fieldname)
    if np.any(v < 0):
        raise ValueError(f"material: {fieldname} must be finite and ≥ 0, got {tuple(v)}")
    return (float(v[0]), float(v[1]), float(v[2]))


@dataclass(eq=False)
class Material:
    """A fixed-function material; the defaults are OpenGL's.

    Attributes
    ----------
    ambient, diffuse, specular, emission
        linear RGB, each ≥ 0 (GL_AMBIENT 0.2,
        GL_DIFFUSE 0.8, GL_SPECULAR 0, GL_EMISSION 0).
    shininess
        specular exponent, 0 … 128 as in OpenGL (GL_SHININESS, default 0).
    texture
        optional ``(H, W, 3|4)`` image, uint8 or float in [0, 1], row 0 at the top;
        it modulates the lit colour (``GL_MODULATE``). The renderer caches it by identity.
    """

    ambient: RGB = (0.2, 0.2, 0.2)
    diffuse: RGB = (0.8, 0.8, 0.8)
    specular: RGB = (0.0, 0.0, 0.0)
    emission: RGB = (0.0, 0.0, 0.0)
    shininess: float = 0.0
    texture: NDArray[Any] | None = field(default=None, repr=False)

    #: Ticks on every assignment of a field of any material, so a renderer can keep what
    #: it derived from the materials (their uniform block, colour bounds) while none changed.
    changes = 0

    def __post_init__(self) -> None:
        self.validate()

    def __setattr__(self, name: str, value: Any) -> None:
        object.__setattr__(self, name, value)
        Material.changes += 1

    def validate(self) -> None:
        """Check and normalise every field; ``ValueError`` names the field."""
        self.ambient = _rgb(self.ambient, "ambient")
        self.diffuse = _rgb(self.diffuse, "diffuse")
        self.specular = _rgb(self.specular, "specular")
        self.emission = _rgb(self.emission, "emission")
        try:
            s = float(self.shininess)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"material: shininess must be a number, got "
                             f"{self.shininess!r}") from exc
        if not (math.isfinite(s) and 0.0 <= s <= 128.0):
            raise ValueError(f"material: shininess must be in [0, 128], got {self.shininess!r}")
        self.shininess = s
        if self.texture is not None:
            self.texture = _check_texture(self.texture)


def _check_texture(tex: Any) -> NDArray[Any]:
    a = np.asarray(tex)
    if a.ndim != 3 or a.shape[2] not in (3, 4) or a.shape[0] < 1 or a.shape[1] < 1:
        raise ValueError(f"material: texture must be (H, W, 3|4), got shape {a.shape}")
    if a.dtype == np.uint8:
        return np.ascontiguousarray(a)
    if not np.issubdtype(a.dtype, np.floating):
        raise ValueError(f"material: texture must be uint8 or float, got {a.dtype}")
    if not np.all(np.isfinite(a)) or a.min() < 0 or a.max() > 1:
        raise ValueError("material: a float texture must be finite and in [0, 1]")
    return np.ascontiguousarray(np.round(a * 255.0).astype(np.uint8))
