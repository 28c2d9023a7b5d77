"""Head-pose traces: a small CSV format, read strictly, written atomically, replayed
deterministically, and recorded from any running source.

Format (see ``docs/tracking.md``)::

    # lightamp head trace v1        <- optional comment lines start with '#'
    t,x,y,z,qx,qy,qz,qw,gx,gy,gz    <- header: column names, any order
    0.0,0.0,1.7,0.0,0.0,0.0,0.0,1.0,0.0,0.0,-1.0
    0.1,0.0,1.7,0.0,0.0,0.0436,0.0,0.999,,,    <- empty gaze: no eye data this sample

- ``t`` seconds, strictly increasing; ``x, y, z`` head position, world metres;
- orientation (head-to-world) as ``qx, qy, qz, qw`` (quaternion, scalar last, any
  non-zero length: it is normalised) **or** ``yaw, pitch, roll`` in degrees
  (``R = Ry(yaw)·Rx(pitch)·Rz(roll)``, positive yaw turns left, pitch looks up, roll
  tilts left);
- optional ``gx, gy, gz``: eye-tracker gaze in *head* coordinates (``0,0,-1`` is straight
  ahead); all three empty on a row means no gaze for that sample.

Blank lines are ignored. Any other malformed content is a :class:`TraceError` that names
the file, the line and the field.
"""

from __future__ import annotations

import csv
import io
import logging
import math
import os
import tempfile
import warnings
from array import array
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ..core import Pose
from ..core.checks import naming_path
from ..core.transforms import quat_from_ypr_deg, quats_from_ypr_deg, ypr_deg_from_quat
from .base import (
    PoseSource,
    SampledTimes,
    SourceStats,
    SourceWrapper,
    clean_pose,
)
from .interp import bracket, slerp_direction, slerp_quat

log = logging.getLogger("lightamp.tracking")

Encoding = Literal["quat", "ypr"]
POSITION = ("x", "y", "z")
QUAT = ("qx", "qy", "qz", "qw")
YPR = ("yaw", "pitch", "roll")
GAZE = ("gx", "gy", "gz")
HEADER_COMMENT = ("# lightamp head trace v1: t s; x,y,z m (world); orientation head-to-world; "
                  "gaze head coords")


class TraceError(ValueError):
    """A malformed trace: ``path``, ``line`` (1-based, or ``None``) and ``field`` say where."""

    def __init__(self, path: str | os.PathLike[str], line: int | None, field: str | None,
                 message: str, reason: str = "parse") -> None:
        self.path, self.line, self.field, self.reason = str(path), line, field, reason
        where = f"{self.path}:{line}" if line is not None else self.path
        what = f" field '{field}':" if field else ""
        super().__init__(f"{where}:{what} {message}")


def _parse_header(path: Path, line: int, names: list[str]) -> tuple[dict[str, int], Encoding,
                                                                      bool]:
    cols = [n.strip() for n in names]
    index: dict[str, int] = {}
    for i, name in enumerate(cols):
        if name in index:
            raise TraceError(path, line, name, "column appears twice in the header")
        index[name] = i
    known = {"t", *POSITION, *QUAT, *YPR, *GAZE}
    unknown = [c for c in cols if c not in known]
    if unknown:
        raise TraceError(path, line, unknown[0],
                         "unknown column (known: t, x,y,z, qx,qy,qz,qw or yaw,pitch,roll, "
                         "optional gx,gy,gz)")
    for name in ("t", *POSITION):
        if name not in index:
            raise TraceError(path, line, name, "required column missing from the header")
    has_q = [n in index for n in QUAT]
    has_e = [n in index for n in YPR]
    if any(has_q) and any(has_e):
        raise TraceError(path, line, None, "give the orientation as qx,qy,qz,qw or as "
                         "yaw,pitch,roll, not both")
    if any(has_q) and not all(has_q):
        missing = QUAT[has_q.index(False)]
        raise TraceError(path, line, missing, "quaternion column missing from the header")
    if any(has_e) and not all(has_e):
        missing = YPR[has_e.index(False)]
        raise TraceError(path, line, missing, "yaw/pitch/roll column missing from the header")
    if not any(has_q) and not any(has_e):
        raise TraceError(path, line, None, "no orientation columns (qx,qy,qz,qw or "
                         "yaw,pitch,roll)")
    has_g = [n in index for n in GAZE]
    if any(has_g) and not all(has_g):
        missing = GAZE[has_g.index(False)]
        raise TraceError(path, line, missing, "gaze needs all of gx,gy,gz")
    return index, ("quat" if all(has_q) else "ypr"), all(has_g)


def _number(path: Path, line: int, name: str, text: str) -> float:
    # float() also takes "1_7" (17), which a CSV writer never means: refuse it.
    try:
        if "_" in text:
            raise ValueError(text)
        v = float(text)
    except ValueError:
        raise TraceError(path, line, name, f"not a number: {text!r}") from None
    if not math.isfinite(v):
        raise TraceError(path, line, name, f"must be finite, got {text!r}", "nonfinite")
    return v


def _unit(v: list[float]) -> list[float] | None:
    """``v`` (finite) scaled to unit length by the fast reader's operations, one by one
    (largest magnitude first, the squares added in order): the same bits; ``None`` if zero."""
    largest = max(abs(x) for x in v)
    if not largest > 0.0:
        return None
    w = [x / largest for x in v]
    length = w[0] * w[0]
    for x in w[1:]:
        length += x * x
    length = math.sqrt(length)
    return [x / length for x in w]


def _parse_row(path: Path, line: int, row: list[str], index: dict[str, int],
               encoding: Encoding, has_gaze: bool) -> tuple[list[float], bool]:
    """One data row as ``t, x,y,z, qx,qy,qz,qw, gx,gy,gz`` (unit quaternion, unit gaze or
    NaN) and whether it has gaze; :class:`TraceError` names the line and field."""
    if len(row) != len(index):
        raise TraceError(path, line, None, f"expected {len(index)} fields, got {len(row)}")
    cell = {name: row[i].strip() for name, i in index.items()}
    t = _number(path, line, "t", cell["t"])
    p = [_number(path, line, n, cell[n]) for n in POSITION]
    if encoding == "quat":
        qn = _unit([_number(path, line, n, cell[n]) for n in QUAT])
        if qn is None:
            raise TraceError(path, line, "qw", "quaternion must be non-zero", "nonfinite")
    else:
        qn = quat_from_ypr_deg(*(_number(path, line, n, cell[n]) for n in YPR)).tolist()
    g = None
    if has_gaze:
        empty = [cell[n] == "" for n in GAZE]
        if all(empty):
            g = None
        elif any(empty):
            raise TraceError(path, line, GAZE[empty.index(True)],
                             "gaze needs all three of gx,gy,gz or none")
        else:
            g = _unit([_number(path, line, n, cell[n]) for n in GAZE])
            if g is None:
                raise TraceError(path, line, "gx", "gaze must be a non-zero direction",
                                 "nonfinite")
    return [t, *p, *qn, *(_NO_GAZE if g is None else g)], g is not None


_NO_GAZE = (math.nan,) * 3


@dataclass
class TraceArrays:
    """A trace as arrays (what :class:`TraceSource` keeps: about 90 bytes a sample).

    ``times`` ``(n,)`` s, strictly increasing; ``position`` ``(n, 3)`` m; ``orientation``
    ``(n, 4)`` unit quaternions; ``gaze`` ``(n, 3)`` unit head-frame directions, NaN on
    rows without gaze; ``has_gaze`` ``(n,)``.
    """

    times: NDArray[np.float64]
    position: NDArray[np.float64]
    orientation: NDArray[np.float64]
    gaze: NDArray[np.float64]
    has_gaze: NDArray[np.bool_]

    def __len__(self) -> int:
        return len(self.times)

    def pose(self, i: int) -> Pose:
        """Sample ``i`` as a :class:`Pose` (fresh arrays)."""
        g = self.gaze[i].copy() if self.has_gaze[i] else None
        return Pose(float(self.times[i]), self.position[i].copy(), self.orientation[i].copy(), g)

    def poses(self) -> list[Pose]:
        return [self.pose(i) for i in range(len(self))]

    @classmethod
    def from_poses(cls, poses: Sequence[Pose]) -> TraceArrays:
        n = len(poses)
        gaze = np.full((n, 3), np.nan)
        has = np.zeros(n, dtype=bool)
        for i, p in enumerate(poses):
            if p.gaze is not None:
                gaze[i], has[i] = p.gaze, True
        return cls(np.array([p.t for p in poses], dtype=np.float64),
                   np.array([p.position for p in poses], dtype=np.float64).reshape(n, 3),
                   np.array([p.orientation for p in poses], dtype=np.float64).reshape(n, 4),
                   gaze, has)


#: Rows pandas parses and hands over at a time (bounds the temporary memory: a few MB).
_CHUNK_ROWS = 16_384
#: Most bytes handed to pandas per read (pandas asks for 256 KiB).
_CHUNK = 256 << 10
_BOM = b"\xef\xbb\xbf"
#: The bytes of plain decimal rows: anything else (letters, quotes, '#', tabs, '_', non-
#: ASCII) sends the file to the careful reader, which decides and names why.
_PLAIN = b"0123456789.+-eE, \r\n"
_COMMA = ord(",")


class _NotPlain(Exception):
    """Raised out of pandas' read: the text needs the careful reader."""


class _CheckedBytes:
    """The file's bytes as pandas' reader asks for them, each piece checked before pandas
    sees it: plain decimal text only (else :class:`_NotPlain`); its commas are counted."""

    def __init__(self, f: io.BufferedReader, length: int) -> None:
        self._f = f
        self.length = length          # bytes to hand over in all
        self.commas = 0
        self.consumed = 0

    def read(self, size: int | None = -1) -> bytes:
        want = _CHUNK if size is None or size < 0 else min(size, _CHUNK)
        data = self._f.read(min(want, self.length - self.consumed))
        if data.translate(None, _PLAIN):   # a byte that is not plain decimal text
            raise _NotPlain
        self.commas += int(np.count_nonzero(np.frombuffer(data, np.uint8) == _COMMA))
        self.consumed += len(data)
        return data


def _find_header(path: Path) -> tuple[int, list[str], int] | None:
    """``(line number, column names, byte offset after it)`` of the header, or ``None``."""
    with path.open("rb") as f:
        lineno = 0
        while raw := f.readline():
            lineno += 1
            if lineno == 1 and raw.startswith(_BOM):
                raw = raw[len(_BOM):]
            try:
                text = raw.decode("utf-8").strip()
            except UnicodeDecodeError as exc:
                raise TraceError(path, lineno, None, f"not UTF-8 text: {exc}") from None
            if not text or text.startswith("#"):
                continue
            try:
                names = next(csv.reader([text]))
            except csv.Error as exc:
                raise TraceError(path, lineno, None, f"unreadable line: {exc}") from None
            return lineno, names, f.tell()
    return None


def _fast_arrays(path: Path, offset: int, index: dict[str, int], encoding: Encoding,
                 has_gaze_cols: bool, length: int | None = None) -> TraceArrays | None:
    """All data rows from byte ``offset`` (to the end, or ``length`` bytes of whole lines)
    parsed by pandas' C reader, its bytes checked on the way in and each chunk of rows
    converted into the final arrays at once (memory: the arrays plus a few MB); ``None``
    when anything needs the careful reader (text that is not a plain decimal number, a row
    of the wrong length, a bad value), which then names the line and field.

    pandas parses floats exactly as Python's ``float`` does (correctly rounded), about
    five times faster than numpy's ``loadtxt`` (``benchmarks/bench_trace.py``)."""
    import pandas as pd  # here, not at the top: importing pandas takes 0.4 s

    columns = len(index)
    out: TraceArrays | None = None
    n = 0
    with path.open("rb") as f:
        size = os.fstat(f.fileno()).st_size - offset if length is None else length
        f.seek(offset)
        source = _CheckedBytes(f, size)
        try:
            with warnings.catch_warnings():     # a first line too long: an error here
                warnings.simplefilter("error", pd.errors.ParserWarning)
                with pd.read_csv(source, header=None, index_col=False,
                                 names=list(range(columns)), dtype=np.float64, engine="c",
                                 keep_default_na=False, na_values=[""],
                                 skip_blank_lines=True, chunksize=_CHUNK_ROWS,
                                 low_memory=False) as reader:
                    for frame in reader:
                        rows = len(frame)
                        if not rows:
                            continue
                        if out is None or n + rows > len(out):
                            # room for the rest at the bytes per row so far (+2 %; up to
                            # a read of the bytes are not parsed yet: rather more rows than
                            # fewer, since a growth may copy the arrays)
                            parsed = max(source.consumed - _CHUNK, source.consumed / 2)
                            rest = (size - source.consumed) * (n + rows) / parsed
                            out = _grown(out, n + rows + int(rest * 1.02) + 1024)
                        cells = {name: frame[i].to_numpy() for name, i in index.items()}
                        if not _convert(cells, encoding, has_gaze_cols, out, n):
                            return None
                        n += rows
        except (_NotPlain, ValueError, pd.errors.ParserWarning):  # ParserError: ValueError
            return None
    # pandas refuses longer lines and fills shorter ones with NaN: with as many commas as
    # the rows need, every line had exactly `columns` cells; and it read the whole file
    if out is None or n == 0 or source.commas != n * (columns - 1) or source.consumed != size:
        return None
    out = _grown(out, n)
    t = out.times
    if n > 1 and not (t[1:] > t[:-1]).all():
        return None
    return out


def _grown(arrays: TraceArrays | None, rows: int) -> TraceArrays:
    """``arrays`` resized in place to ``rows`` rows (new, uninitialised, if ``None``):
    realloc, so the rows already read are neither copied nor held twice."""
    if arrays is None:
        return TraceArrays(np.empty(rows), np.empty((rows, 3)), np.empty((rows, 4)),
                           np.empty((rows, 3)), np.zeros(rows, dtype=bool))
    for name in ("times", "position", "orientation", "gaze", "has_gaze"):
        a = getattr(arrays, name)
        a.resize((rows, *a.shape[1:]), refcheck=False)
    return arrays


def _normalise_into(target: NDArray[np.float64], cols: Sequence[NDArray[np.float64]]
                    ) -> NDArray[np.float64]:
    """Write the rows made of the columns ``cols`` into ``target`` scaled to unit length
    as the careful reader's ``_unit`` scales one row (by the largest magnitude first, so
    nothing overflows; the same operations, so the same bits); returns that largest
    magnitude per row, which is 0 or not finite where the row cannot be scaled (NaN for
    rows of empty cells: they stay NaN)."""
    largest = np.abs(cols[0])
    for c in cols[1:]:
        np.maximum(largest, np.abs(c), out=largest)
    with np.errstate(invalid="ignore", divide="ignore"):
        scaled = [c / largest for c in cols]
        length = scaled[0] * scaled[0]
        for w in scaled[1:]:
            length += w * w
        np.sqrt(length, out=length)
        for j, w in enumerate(scaled):
            np.divide(w, length, out=target[:, j])
    return largest


def _convert(col: dict[str, NDArray[np.float64]], encoding: Encoding, has_gaze_cols: bool,
             out: TraceArrays, at: int) -> bool:
    """Check one chunk's rows, given as columns by name, and write them into ``out`` from
    row ``at``; ``False`` if any row is bad."""
    k = slice(at, at + len(col["t"]))
    angles = QUAT if encoding == "quat" else YPR
    main = ["t", *POSITION, *angles]
    for name in main:
        if not np.isfinite(col[name]).all():
            return False
    out.times[k] = col["t"]
    position = out.position[k]
    for j, name in enumerate(POSITION):
        position[:, j] = col[name]
    if encoding == "quat":
        if not (_normalise_into(out.orientation[k], [col[c] for c in QUAT]) > 0).all():
            return False                # a zero quaternion (the cells are finite)
    else:
        out.orientation[k] = quats_from_ypr_deg(np.stack([col[c] for c in YPR], axis=1))
    if not has_gaze_cols:
        out.gaze[k] = np.nan
        out.has_gaze[k] = False
        return True
    gx, gy, gz = (col[c] for c in GAZE)
    has = ~np.isnan(gx)
    if (np.isnan(gy) == has).any() or (np.isnan(gz) == has).any():
        return False                   # some but not all of a row's gaze cells empty
    out.has_gaze[k] = has
    largest = _normalise_into(out.gaze[k], [gx, gy, gz])
    return bool(((largest > 0) & (largest < np.inf) == has).all())   # no zero, no inf


def read_trace_arrays(path: str | os.PathLike[str], *, strict: bool = True,
                      stats: SourceStats | None = None) -> TraceArrays:
    """:func:`read_trace` into arrays: pandas' C reader parses a well-formed file in chunks
    (a million rows in under 2 s, under 200 MiB); a file with anything wrong in it is
    read row by row, so the error names the file, line and field (or, lenient, the bad
    rows are dropped and counted); strict, only its blocks of lines that fail the fast
    checks are (:func:`_strict_blocks`)."""
    p = Path(path)
    stats = stats if stats is not None else SourceStats(name=str(p))
    try:
        found = _find_header(p)
    except OSError as exc:
        raise naming_path(exc, p) from None
    if found is None:
        raise TraceError(p, None, None, "no header line (e.g. t,x,y,z,qx,qy,qz,qw)")
    lineno, names, offset = found
    index, encoding, has_gaze = _parse_header(p, lineno, names)
    arrays = _fast_arrays(p, offset, index, encoding, has_gaze)
    if arrays is None:
        if strict:
            arrays = _strict_blocks(p, lineno, offset, (index, encoding, has_gaze), stats)
            if arrays is not None:
                return arrays
        return _read_rows(p, strict=strict, stats=stats)
    stats.received += len(arrays)
    stats.accepted += len(arrays)
    return arrays


def read_trace(path: str | os.PathLike[str], *, strict: bool = True,
               stats: SourceStats | None = None) -> list[Pose]:
    """Read a trace file into poses (unit quaternions, unit gaze or ``None``).

    Parameters
    ----------
    path
        the CSV file (UTF-8, with or without a byte-order mark).
    strict
        ``True`` (default): the first bad row raises :class:`TraceError`, naming file,
        line and field. ``False``: bad rows (unparsable, non-finite, out-of-order or
        duplicate times) are dropped, logged with file and line, and counted in ``stats``.
        A bad header raises either way.
    stats
        counts for the lenient mode (a new one is made if omitted).

    Raises
    ------
    TraceError
        Malformed content; also a trace with no samples.
    """
    return read_trace_arrays(path, strict=strict, stats=stats).poses()


Header = tuple[dict[str, int], Encoding, bool]


def _undecodable_line(p: Path) -> tuple[int | None, UnicodeDecodeError | str]:
    """The first line of ``p`` that is not UTF-8, and why (its position within that line):
    a text stream's decoder fails a whole buffer ahead, so it cannot say where."""
    with p.open("rb") as f:
        for lineno, raw in enumerate(f, start=1):
            try:
                (raw[len(_BOM):] if lineno == 1 and raw.startswith(_BOM) else raw).decode()
            except UnicodeDecodeError as exc:
                return lineno, exc
    return None, "undecodable text"


def _read_rows(p: Path, *, strict: bool, stats: SourceStats) -> TraceArrays:
    """The careful reader: row by row, naming the line and field of anything wrong. The
    file is read as a stream and the samples kept as 11 floats a row (not as poses), so
    a big file with something wrong in it costs about as much memory as a good one."""
    try:
        with p.open(encoding="utf-8-sig") as f:
            kept, has_gaze, header, _ = _careful_rows(p, enumerate(f, start=1),
                                                      strict=strict, stats=stats)
    except UnicodeDecodeError:
        line, exc = _undecodable_line(p)
        raise TraceError(p, line, None, f"not UTF-8 text: {exc}") from None
    if header is None:
        raise TraceError(p, None, None, "no header line (e.g. t,x,y,z,qx,qy,qz,qw)")
    if not has_gaze:                      # one entry a row kept
        raise TraceError(p, None, None, "no samples after the header")
    if stats.dropped_total:
        stats.log_summary(logging.WARNING)
    return _kept_arrays(kept, has_gaze)


def _kept_arrays(kept: array, has_gaze: bytearray) -> TraceArrays:
    """The careful reader's rows as :class:`TraceArrays`."""
    rows = np.frombuffer(kept, dtype=np.float64).reshape(-1, 11)
    return TraceArrays(rows[:, 0].copy(), rows[:, 1:4].copy(), rows[:, 4:8].copy(),
                       rows[:, 8:11].copy(), np.frombuffer(has_gaze, dtype=bool).copy())


def _careful_rows(p: Path, lines: Iterable[tuple[int, str]], *, strict: bool,
                  stats: SourceStats, header: Header | None = None,
                  last: tuple[float, int] = (-math.inf, 0)
                  ) -> tuple[array, bytearray, Header | None, tuple[float, int]]:
    """The careful reader's loop over numbered lines: the rows kept (``t, x,y,z,
    qx,qy,qz,qw, gx,gy,gz`` each), which of them have gaze, the header and the last good
    time and its line; from a later line on given the ``header`` and the ``last``."""
    kept = array("d")
    has_gaze = bytearray()
    last_t, last_line = last
    for lineno, raw in lines:
        stripped = raw.strip()
        if not stripped or stripped.startswith("#"):
            continue
        try:
            row = next(csv.reader([stripped]))
        except csv.Error as exc:
            if header is None or strict:
                raise TraceError(p, lineno, None, f"unreadable line: {exc}") from None
            stats.received += 1
            stats.drop("parse", f"{p}:{lineno}: unreadable line: {exc}")
            continue
        if header is None:
            header = _parse_header(p, lineno, row)
            continue
        stats.received += 1
        try:
            values, gaze = _parse_row(p, lineno, row, *header)
            t = values[0]
            if t < last_t:
                raise TraceError(p, lineno, "t", f"time {t} is earlier than {last_t} on line "
                                 f"{last_line} (times must increase)", "order")
            if t == last_t:
                raise TraceError(p, lineno, "t", f"duplicate time {t} (also on line "
                                 f"{last_line})", "duplicate")
        except TraceError as exc:
            if strict:
                raise
            stats.drop(exc.reason, str(exc))
            continue
        kept.extend(values)
        has_gaze.append(gaze)
        stats.accepted += 1
        last_t, last_line = t, lineno
    return kept, has_gaze, header, (last_t, last_line)


#: Bytes of a block of a strict read after the fast path refused (:func:`_strict_blocks`).
_BLOCK = 1 << 20


def _strict_blocks(p: Path, header_line: int, offset: int, header: Header,
                   stats: SourceStats) -> TraceArrays | None:
    """A strict read of ``p`` block by block, for a file the fast path refused: a block of
    lines the fast path takes (:func:`_fast_arrays` on its bytes) holds only rows the
    careful reader takes (its samples are kept as they are); a block refused is read row by
    row, given the last good time and its line. So the samples, the first error
    (:class:`TraceError`) and the counts in ``stats`` are the careful reader's, and only
    the refused blocks pay its price. ``None`` for text it cannot decode, or lone carriage
    returns before the header (the caller then reads the whole file carefully; ``stats``
    untouched)."""
    rest = SourceStats(name=stats.name)      # the careful blocks' counts
    good, line = 0, header_line + 1          # rows passed; the block's first line
    last = (-math.inf, 0)
    out: TraceArrays | None = None
    n = 0
    with p.open("rb") as f:
        size = os.fstat(f.fileno()).st_size
        before = f.read(offset)
        if before.count(b"\r") != before.count(b"\r\n"):   # lines counted otherwise
            return None
        try:
            while True:
                start = f.tell()
                block = f.read(_BLOCK)
                if not block:
                    break
                block += f.readline()
                # lone carriage returns would make the lines counted here wrong
                rows = (_fast_arrays(p, start, *header, len(block))
                        if block.count(b"\r") == block.count(b"\r\n") else None)
                if rows is not None and rows.times[0] > last[0]:
                    last = (float(rows.times[-1]), line + block.rstrip().count(b"\n"))
                    good += len(rows)
                    line += block.count(b"\n")
                else:
                    try:
                        lines = list(io.StringIO(block.decode("utf-8"), newline=None))
                    except UnicodeDecodeError:
                        return None
                    kept, has_gaze, _, last = _careful_rows(
                        p, enumerate(lines, start=line), strict=True, stats=rest,
                        header=header, last=last)
                    rows = _kept_arrays(kept, has_gaze)
                    line += len(lines)
                if len(rows):
                    if out is None or n + len(rows) > len(out):
                        done = f.tell()
                        out = _grown(out, n + len(rows) + int((size - done) * (n + len(rows))
                                                              / done * 1.05) + 1024)
                    for name in ("times", "position", "orientation", "gaze", "has_gaze"):
                        getattr(out, name)[n:n + len(rows)] = getattr(rows, name)
                    n += len(rows)
        except TraceError:
            stats.received += good + rest.received
            stats.accepted += good + rest.accepted
            raise
    stats.received += good + rest.received
    stats.accepted += good + rest.accepted
    if out is None or n == 0:
        raise TraceError(p, None, None, "no samples after the header")
    return _grown(out, n)


def _fmt(v: float) -> str:
    return repr(float(v))


def write_trace(path: str | os.PathLike[str], poses: Iterable[Pose], *,
                orientation: Encoding = "quat", gaze: bool | None = None,
                comment: str | None = HEADER_COMMENT) -> int:
    """Write poses to a trace file atomically; returns the number of rows written.

    The rows go to a temporary file in the same folder, which replaces ``path`` only when
    every row is written and flushed: an error (a non-finite pose, times that do not
    increase) raises ``ValueError`` naming the pose and leaves ``path`` untouched and no
    temporary file behind.

    Parameters
    ----------
    orientation
        ``"quat"`` (qx,qy,qz,qw; exact) or ``"ypr"`` (yaw,pitch,roll degrees).
    gaze
        write gx,gy,gz columns; ``None`` (default) writes them if any pose has gaze.
    comment
        a first ``#`` line (``None`` for none).
    """
    if orientation not in ("quat", "ypr"):
        raise ValueError(f"write_trace: orientation must be 'quat' or 'ypr', got "
                         f"{orientation!r}")
    items: Sequence[Pose] = poses if isinstance(poses, Sequence) else list(poses)
    with_gaze = any(p.gaze is not None for p in items) if gaze is None else bool(gaze)
    cols = ["t", *POSITION, *(QUAT if orientation == "quat" else YPR)]
    if with_gaze:
        cols += GAZE
    target = Path(path)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp",
                                    dir=target.parent)
    tmp = Path(tmp_name)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
            if comment:
                f.write(comment if comment.startswith("#") else f"# {comment}")
                f.write("\n")
            w = csv.writer(f, lineterminator="\n")
            w.writerow(cols)
            last_t = -math.inf
            for i, pose in enumerate(items):
                clean, reason, detail = clean_pose(pose)
                if clean is None:
                    raise ValueError(f"write_trace {target}: pose {i}: {detail} ({reason})")
                if not clean.t > last_t:
                    raise ValueError(f"write_trace {target}: pose {i}: t={clean.t} must be "
                                     f"later than t={last_t} of pose {i - 1}")
                last_t = clean.t
                if orientation == "quat":
                    o = clean.orientation
                else:
                    o = ypr_deg_from_quat(clean.orientation)
                row = [clean.t, *clean.position, *o]
                cells = [_fmt(v) for v in row]
                if with_gaze:
                    cells += ["", "", ""] if clean.gaze is None else [_fmt(v) for v in clean.gaze]
                w.writerow(cells)
            f.flush()
            os.fsync(f.fileno())
        umask = os.umask(0)          # mkstemp makes 0600; give the file the usual mode
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, target)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise naming_path(exc, target) from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return len(items)


class TraceSource(SampledTimes):
    """Replays a trace: ``sample(t)`` interpolates between the recorded samples.

    Position is interpolated linearly, orientation by shortest-arc slerp, gaze along the
    great circle (where one side has no gaze, the nearer sample's gaze is used). Before
    the first sample and after the last, the first / last pose is held. The result is a
    pure function of ``t``: replaying twice gives identical poses, bit for bit; at a
    recorded time the recorded pose comes back exactly.

    Parameters
    ----------
    trace
        a path to a trace file, or a sequence of poses (times strictly increasing).
    strict
        for files, as in :func:`read_trace`.
    time_offset
        seconds added to the frame time before looking it up (``sample(0)``
        plays the trace from ``start`` when ``time_offset = start``).
    """

    def __init__(self, trace: str | os.PathLike[str] | Sequence[Pose], *, strict: bool = True,
                 time_offset: float = 0.0) -> None:
        self.stats = SourceStats(name=str(trace) if isinstance(trace, str | os.PathLike)
                                 else "trace")
        if isinstance(trace, str | os.PathLike):
            arrays = read_trace_arrays(trace, strict=strict, stats=self.stats)
        else:
            poses: list[Pose] = []
            for i, pose in enumerate(trace):
                clean, _reason, detail = clean_pose(pose)
                if clean is None:
                    raise ValueError(f"TraceSource: pose {i}: {detail}")
                if poses and not clean.t > poses[-1].t:
                    raise ValueError(f"TraceSource: pose {i}: t={clean.t} must be later than "
                                     f"t={poses[-1].t} of pose {i - 1}")
                poses.append(clean)
            if not poses:
                raise ValueError("TraceSource: need at least one pose")
            arrays = TraceArrays.from_poses(poses)
        if not math.isfinite(time_offset):
            raise ValueError(f"TraceSource: time_offset must be finite, got {time_offset!r}")
        self.time_offset = float(time_offset)
        self.arrays = arrays
        self.times = arrays.times
        self._pos = arrays.position
        self._quat = arrays.orientation

    @property
    def poses(self) -> list[Pose]:
        """The samples as poses (built on each call: the source keeps arrays)."""
        return self.arrays.poses()

    def __len__(self) -> int:
        return len(self.times)

    def sample(self, t: float) -> Pose:
        """The replayed pose for frame time ``t``, stamped ``t``."""
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"TraceSource.sample: t must be finite, got {t}")
        i, u = bracket(self.times, t + self.time_offset)
        a = self.arrays
        if len(self.times) == 1 or u == 0.0 or u == 1.0:
            k = i + 1 if u == 1.0 and len(self.times) > 1 else i
            return Pose(t, a.position[k].copy(), a.orientation[k].copy(),
                        a.gaze[k].copy() if a.has_gaze[k] else None)
        p0, p1 = self._pos[i], self._pos[i + 1]
        # (1-u)·a + u·b: no overflow between ±1e308 (a + u·(b − a) overflows there)
        p = (1.0 - u) * p0 + u * p1
        q = slerp_quat(self._quat[i], self._quat[i + 1], u)
        ga = a.gaze[i] if a.has_gaze[i] else None
        gb = a.gaze[i + 1] if a.has_gaze[i + 1] else None
        if ga is not None and gb is not None:
            g = slerp_direction(ga, gb, u)
        else:
            near = ga if u < 0.5 else gb
            g = None if near is None else near.copy()
        return Pose(t, p, q, g)


class TraceRecorder(SourceWrapper):
    """Wraps any source and records the pose in effect at every frame; ``save`` writes it.

    ``sample(t)`` passes the wrapped source's answer through unchanged. The recording holds
    one row per frame time (strictly increasing; a repeated time is not recorded twice):
    the new pose, or, when the source had nothing new, the held one, re-stamped with the
    frame time. Replaying the saved trace at the same frame times therefore gives the same
    poses the session used.

    Parameters
    ----------
    source
        the source to record.
    hold
        also record the held pose on frames where the source returned ``None``
        (default ``True``); ``False`` records only the poses the source returned.
    """

    def __init__(self, source: PoseSource, *, hold: bool = True) -> None:
        self.source = source
        self.hold = hold
        self.poses: list[Pose] = []
        self._last: Pose | None = None

    @property
    def stats(self) -> SourceStats | None:
        """The wrapped source's statistics, if it keeps any."""
        return getattr(self.source, "stats", None)

    def sample(self, t: float) -> Pose | None:
        pose = self.source.sample(t)
        if pose is not None:
            self._last = pose
        current = pose if pose is not None or not self.hold else self._last
        if current is not None and (not self.poses or float(t) > self.poses[-1].t):
            self.poses.append(Pose(float(t), current.position, current.orientation,
                                   current.gaze))
        return pose

    def save(self, path: str | os.PathLike[str], *, orientation: Encoding = "quat") -> int:
        """Write the recording atomically (see :func:`write_trace`); returns the row count."""
        if not self.poses:
            raise ValueError(f"TraceRecorder.save {path}: nothing recorded yet")
        return write_trace(path, self.poses, orientation=orientation)

