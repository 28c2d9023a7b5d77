"""The "10° visual field" of the flash rules, as pixel boxes on a sampling grid.

WCAG 2.x counts a flash only when the changing area exceeds 25 % of *some* 10° visual
field. Two conventions map that field onto an image:

- **flat** (a monitor at a typical viewing distance, WCAG's own note): a 341×256 px
  rectangle of a 1024×768 frame, scaled with the frame;
- **hmd** (a head-mounted display): a field 10° wide and 10° high in angle about its
  centre ray, computed from the view's projection. Pixels near the edge of an HMD view
  cover less solid angle, so there the field spans more pixels; each grid sample is
  weighted by its solid angle, so shares are shares of the field's solid angle.

The analysis runs on a grid that samples every ``stride``-th pixel (one sample per
``stride × stride`` block, at its centre): the field's shorter side spans at least
``samples_per_field`` samples, so area shares move by at most a few per cent at the
field's edges (see docs/safety.md). Field centres are placed every quarter field; each
field lies inside the image. The fields form a lattice of row spans × column spans, so
the sums over all of them are two small matrix products per frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lightamp.core.view import Fov

Convention = Literal["hmd", "flat"]

#: WCAG's flat-screen stand-in for a 10° field: 341×256 px of a 1024×768 frame.
FLAT_FIELD_PX = (341, 256)
FLAT_FRAME_PX = (1024, 768)
#: Angular size of the field (degrees, width and height) on an HMD.
FIELD_DEG = 10.0
#: Default number of grid samples along the field's shorter side.
SAMPLES_PER_FIELD = 32
#: Field centres are this fraction of a field apart.
CENTRE_STEP = 0.25


class FieldError(ValueError):
    """A field of view or frame size the 10° field cannot be placed in."""


@dataclass(frozen=True)
class FieldGeometry:
    """Where the 10° fields lie on a frame, in grid cells.

    Attributes
    ----------
    convention
        ``"hmd"`` or ``"flat"``.
    frame_size
        ``(width, height)`` of the frames, pixels.
    stride
        pixels between grid samples (1: every pixel).
    offset
        pixel index of the first sample in each axis (the centre of its block).
    weights
        ``(gh, gw)`` solid-angle weight of each sample (all 1 for ``flat``).
    rows, cols
        ``(ny, gh)`` and ``(nx, gw)``: which grid rows (columns) each row (column) of
        fields covers, as 0/1; field ``iy·nx + ix`` is row span ``iy`` × column span
        ``ix``.
    field_weight
        ``(n_fields,)`` total weight of each field.
    field_px
        typical field size in pixels ``(w, h)`` (the centre field's, for hmd).
    description
        one line naming the convention, for reports.
    """

    convention: Convention
    frame_size: tuple[int, int]
    stride: int
    offset: tuple[int, int]
    weights: NDArray[np.float64]
    rows: NDArray[np.float64]
    cols: NDArray[np.float64]
    field_weight: NDArray[np.float64]
    field_px: tuple[int, int]
    description: str

    @property
    def grid_shape(self) -> tuple[int, int]:
        return self.weights.shape  # type: ignore[return-value]

    @property
    def n_fields(self) -> int:
        return int(self.field_weight.shape[0])

    def sample(self, frame: NDArray) -> NDArray:
        """The grid's samples of a ``(H, W, …)`` frame (a strided view, no copy)."""
        oy, ox = self.offset
        s = self.stride
        gh, gw = self.grid_shape
        return frame[oy:oy + s * gh:s, ox:ox + s * gw:s]

    def box_sums(self, planes: NDArray[np.float64]) -> NDArray[np.float64]:
        """Sums of ``planes`` ``(k, gh, gw)`` over every field: ``(k, n_fields)``.

        The fields form a lattice of row spans × column spans, so the sums are two matrix
        products, ``rows @ plane @ colsᵀ``: 3–7× faster here than a summed-area table with
        four look-ups per field (docs/safety.md)."""
        return np.matmul(np.matmul(self.rows, planes), self.cols.T).reshape(planes.shape[0], -1)

    def spans(self) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """Each field's box in grid cells, half-open: ``((y0, y1), (x0, x1))``, each a
        ``(2, n_fields)`` array."""
        def ends(m: NDArray) -> NDArray[np.intp]:
            on = m > 0
            return np.stack([on.argmax(axis=1), m.shape[1] - on[:, ::-1].argmax(axis=1)])
        (y0, y1), (x0, x1) = ends(self.rows), ends(self.cols)
        yy0, xx0 = (v.ravel() for v in np.meshgrid(y0, x0, indexing="ij"))
        yy1, xx1 = (v.ravel() for v in np.meshgrid(y1, x1, indexing="ij"))
        return np.stack([yy0, yy1]), np.stack([xx0, xx1])


def _grid(width: int, height: int, field_short_px: float, samples: int,
          stride: int | None) -> tuple[int, tuple[int, int], tuple[int, int]]:
    if stride is None:
        stride = max(1, int(field_short_px // samples))
    if int(stride) != stride or stride < 1:
        raise FieldError(f"stride must be an integer ≥ 1, got {stride!r}")
    s = int(stride)
    gw, gh = width // s, height // s
    if gw < 1 or gh < 1:
        raise FieldError(f"frame {width}×{height} is smaller than one grid cell ({s} px)")
    return s, (s // 2, s // 2), (gw, gh)


def _centres(n_cells: int, field_cells: int) -> NDArray[np.intp]:
    """Start cells of fields of ``field_cells`` inside ``n_cells``, a quarter field apart
    (the last one flush with the far edge)."""
    last = n_cells - field_cells
    step = max(1, int(round(field_cells * CENTRE_STEP)))
    starts = np.arange(0, last + 1, step)
    if starts[-1] != last:
        starts = np.append(starts, last)
    return starts


def _indicator(starts: NDArray, ends: NDArray, count: int) -> NDArray[np.float64]:
    """``(len(starts), count)``: 1 where ``start ≤ i < end``, per span."""
    i = np.arange(count)
    return ((i >= starts[:, None]) & (i < ends[:, None])).astype(np.float64)


def flat_fields(width: int, height: int, *, stride: int | None = None,
                samples_per_field: int = SAMPLES_PER_FIELD) -> FieldGeometry:
    """The flat-screen convention: a 341×256-of-1024×768 rectangle, scaled with the frame."""
    width, height = _size(width, height)
    fw = max(1, round(FLAT_FIELD_PX[0] * width / FLAT_FRAME_PX[0]))
    fh = max(1, round(FLAT_FIELD_PX[1] * height / FLAT_FRAME_PX[1]))
    s, offset, (gw, gh) = _grid(width, height, min(fw, fh), samples_per_field, stride)
    cw, ch = max(1, min(gw, round(fw / s))), max(1, min(gh, round(fh / s)))
    ys, xs = _centres(gh, ch), _centres(gw, cw)
    rows, cols = _indicator(ys, ys + ch, gh), _indicator(xs, xs + cw, gw)
    weights = np.ones((gh, gw))
    desc = (f"flat: 10° field = {FLAT_FIELD_PX[0]}×{FLAT_FIELD_PX[1]} px of "
            f"{FLAT_FRAME_PX[0]}×{FLAT_FRAME_PX[1]}, scaled: {fw}×{fh} px of {width}×{height}")
    return FieldGeometry("flat", (width, height), s, offset, weights, rows, cols,
                         np.full(ys.size * xs.size, float(cw * ch)), (fw, fh), desc)


def tan_extents_from_fov(h_fov_deg: float, v_fov_deg: float) -> tuple[float, ...]:
    """``(left, right, down, up)`` tangents of a symmetric view of ``h × v`` degrees."""
    for name, f in (("horizontal", h_fov_deg), ("vertical", v_fov_deg)):
        if not (isinstance(f, int | float) and math.isfinite(f) and FIELD_DEG <= f < 180.0):
            raise FieldError(f"{name} field of view must be in [{FIELD_DEG:g}, 180) degrees "
                             f"(a 10° field must fit), got {f!r}")
    th, tv = math.tan(math.radians(h_fov_deg) / 2), math.tan(math.radians(v_fov_deg) / 2)
    return -th, th, -tv, tv


def tan_extents_of(fov: Fov) -> tuple[float, ...]:
    """``(left, right, down, up)`` tangents of a :class:`~lightamp.core.Fov` (an eye's
    four angles, as OpenXR gives them), refused if a 10° field does not fit."""
    left, right, up, down = fov.tangents
    h = math.degrees(fov.horizontal)
    v = math.degrees(fov.vertical)
    if min(h, v) < FIELD_DEG:
        raise FieldError(f"field of view {h:.3g}°×{v:.3g}° is too small for a "
                         f"{FIELD_DEG:g}° field")
    return left, right, down, up


def tan_extents_from_projection(projection: ArrayLike) -> tuple[float, ...]:
    """``(left, right, down, up)`` tangents of an OpenGL perspective projection (4×4,
    column vectors; symmetric or off-axis, as OpenXR's)."""
    p = np.asarray(projection, dtype=np.float64)
    if p.shape != (4, 4) or not np.isfinite(p).all() or p[0, 0] <= 0 or p[1, 1] <= 0:
        raise FieldError("projection must be a finite 4×4 perspective matrix")
    # At z = −1 a ray through tan-plane point (a, b) lands at x_ndc = P00·a − P02.
    left, right = (-1.0 + p[0, 2]) / p[0, 0], (1.0 + p[0, 2]) / p[0, 0]
    down, up = (-1.0 + p[1, 2]) / p[1, 1], (1.0 + p[1, 2]) / p[1, 1]
    return left, right, down, up


def hmd_fields(width: int, height: int, tan_extents: tuple[float, float, float, float], *,
               stride: int | None = None, samples_per_field: int = SAMPLES_PER_FIELD,
               centre_step: float = CENTRE_STEP, name: str = "") -> FieldGeometry:
    """The HMD convention: fields 10° × 10° in angle, from the view's tangent extents
    ``(left, right, down, up)`` (``tan`` of the four half-angles, left/down negative),
    their centres ``centre_step`` fields apart."""
    width, height = _size(width, height)
    left, right, down, up = (float(v) for v in tan_extents)
    h_deg = math.degrees(math.atan(right) - math.atan(left))
    v_deg = math.degrees(math.atan(up) - math.atan(down))
    if not (left < right and down < up) or min(h_deg, v_deg) < FIELD_DEG:
        raise FieldError(f"field of view {h_deg:.3g}°×{v_deg:.3g}° is too small for a "
                         f"{FIELD_DEG:g}° field (need at least {FIELD_DEG:g}° each way)")
    half = math.radians(FIELD_DEG / 2)
    # Pixels per tangent unit; the field at the centre of the tangent plane is the smallest.
    px_x, px_y = width / (right - left), height / (up - down)
    centre_px = (2 * math.tan(half) * px_x, 2 * math.tan(half) * px_y)
    s, (oy, ox), (gw, gh) = _grid(width, height, min(centre_px), samples_per_field, stride)
    # Tangent-plane coordinates of the sample centres; row 0 at the top.
    a = left + (ox + s * np.arange(gw) + 0.5) / px_x
    b = up - (oy + s * np.arange(gh) + 0.5) / px_y
    aa, bb = np.meshgrid(a, b)
    weights = (1.0 + aa * aa + bb * bb) ** -1.5            # solid angle per tangent area

    def cells(lo_tan: float, hi_tan: float, t: NDArray, count: int, first: float,
              per_px: float, flip: bool) -> tuple[NDArray, NDArray, NDArray]:
        """Field boxes along one axis: centres every quarter field in angle."""
        lo_ang, hi_ang = math.atan(lo_tan) + half, math.atan(hi_tan) - half
        span = hi_ang - lo_ang
        n = max(1, int(math.floor(span / (2 * half * centre_step))) + 1)
        centre = np.linspace(lo_ang, hi_ang, n) if n > 1 else np.array([(lo_ang + hi_ang) / 2])
        t0, t1 = np.tan(centre - half), np.tan(centre + half)
        if flip:                                             # rows grow downward
            p0, p1 = (first - t1) * per_px, (first - t0) * per_px
        else:
            p0, p1 = (t0 - first) * per_px, (t1 - first) * per_px
        off = ox if not flip else oy
        c0 = np.clip(np.round((p0 - off) / s), 0, count - 1).astype(np.intp)
        c1 = np.clip(np.round((p1 - off) / s), 1, count).astype(np.intp)
        return c0, np.maximum(c1, c0 + 1), centre

    x0, x1, _ = cells(left, right, a, gw, left, px_x, False)
    y0, y1, _ = cells(down, up, b, gh, up, px_y, True)
    rows, cols = _indicator(y0, y1, gh), _indicator(x0, x1, gw)
    geom = FieldGeometry("hmd", (width, height), s, (oy, ox), weights, rows, cols,
                         np.ones(y0.size * x0.size),
                         (round(centre_px[0]), round(centre_px[1])), "")
    field_weight = geom.box_sums(weights[None])[0]
    label = f" ({name})" if name else ""
    desc = (f"hmd{label}: 10° field in angle from a {h_deg:.1f}°×{v_deg:.1f}° view; "
            f"{round(centre_px[0])}×{round(centre_px[1])} px at the centre of "
            f"{width}×{height}, more toward the edges")
    return FieldGeometry("hmd", (width, height), s, (oy, ox), weights, rows, cols,
                         field_weight, geom.field_px, desc)


def _size(width: int, height: int) -> tuple[int, int]:
    if int(width) != width or int(height) != height or width < 1 or height < 1:
        raise FieldError(f"frame size must be positive integers, got {width}×{height}")
    return int(width), int(height)
