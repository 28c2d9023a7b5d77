"""Trace reading at scale and in odd encodings: numpy's fast path gives the same samples as
the careful row-by-row reader; errors in a big file still name file, line and field;
a UTF-8 byte-order mark is accepted; ``1_7`` is not a number; replay between huge
positions does not overflow. Real files throughout."""

import numpy as np
import pytest

from lightamp.core import Pose
from lightamp.tracking import SourceStats, TraceError, TraceSource, read_trace, write_trace
from lightamp.tracking import trace as trace_module
from lightamp.tracking.trace import read_trace_arrays


def messy_rows(n, seed=0):
    """A trace with gaze on some rows, comments, blank and CRLF lines."""
    rng = np.random.default_rng(seed)
    lines = ["# a comment", "t,x,y,z,qx,qy,qz,qw,gx,gy,gz"]
    for i in range(n):
        v = rng.normal(size=10)
        cells = [repr(i / 60)] + [repr(float(x)) for x in v[:7]]
        cells += ["", "", ""] if i % 5 == 2 else [repr(float(x)) for x in v[7:]]
        lines.append(",".join(cells))
        if i % 97 == 0:
            lines.append("")
    return "\r\n".join(lines[:50]) + "\n" + "\n".join(lines[50:]) + "\n"


def test_fast_path_equals_the_careful_reader(tmp_path, monkeypatch):
    path = tmp_path / "t.csv"
    path.write_text(messy_rows(3000))
    fast = read_trace_arrays(path)
    monkeypatch.setattr(trace_module, "_fast_arrays", lambda *a: None)
    careful = read_trace_arrays(path)
    assert len(fast) == len(careful) == 3000
    np.testing.assert_array_equal(fast.times, careful.times)
    np.testing.assert_array_equal(fast.position, careful.position)
    np.testing.assert_allclose(fast.orientation, careful.orientation, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(fast.has_gaze, careful.has_gaze)
    np.testing.assert_allclose(fast.gaze[fast.has_gaze], careful.gaze[careful.has_gaze],
                               rtol=0, atol=1e-15)


def test_both_readers_normalise_to_the_same_bits(tmp_path, monkeypatch):
    """Huge, tiny and ordinary quaternions and gazes: the fast path's column operations and
    the careful reader's per-row ones give identical floats."""
    rng = np.random.default_rng(7)
    v = rng.normal(size=(2000, 7)) * np.exp(rng.uniform(-600, 600, size=(2000, 1)))
    lines = ["t,x,y,z,qx,qy,qz,qw,gx,gy,gz"] + [
        ",".join([repr(i / 60), "0", "1.7", "0", *map(repr, row.tolist())]) for i, row in
        enumerate(v)]
    path = tmp_path / "scaled.csv"
    path.write_text("\n".join(lines) + "\n")
    with monkeypatch.context() as m:
        m.setattr(trace_module, "_read_rows", lambda *a, **k: pytest.fail("careful reader"))
        fast = read_trace_arrays(path)
    monkeypatch.setattr(trace_module, "_fast_arrays", lambda *a: None)
    careful = read_trace_arrays(path)
    np.testing.assert_array_equal(fast.orientation, careful.orientation)
    np.testing.assert_array_equal(fast.gaze, careful.gaze)
    assert np.isfinite(fast.orientation).all() and np.isfinite(fast.gaze).all()


def test_fast_path_is_taken_for_a_clean_file(tmp_path, monkeypatch):
    path = tmp_path / "t.csv"
    path.write_text(messy_rows(200))
    monkeypatch.setattr(trace_module, "_read_rows",
                        lambda *a, **k: pytest.fail("the careful reader ran"))
    assert len(read_trace_arrays(path)) == 200


@pytest.mark.parametrize("bad, field, words", [
    ("nan", "y", "finite"), ("1_7", "y", "not a number"), ("abc", "y", "not a number"),
    ("1e999", "y", "finite"), ("", "y", "not a number"),
])
def test_an_error_deep_in_a_big_file_names_its_line_and_field(tmp_path, bad, field, words):
    text = messy_rows(5_000).splitlines()
    k = 4_000
    cells = text[k].split(",")
    cells[2] = bad
    text[k] = ",".join(cells)
    path = tmp_path / "big.csv"
    path.write_text("\n".join(text) + "\n")
    with pytest.raises(TraceError) as err:
        read_trace_arrays(path)
    assert err.value.line == k + 1 and err.value.field == field
    assert str(err.value).startswith(f"{path}:{k + 1}: field '{field}':")
    assert words in str(err.value)


def test_underscores_are_not_digit_separators(tmp_path):
    path = tmp_path / "u.csv"
    path.write_text("t,x,y,z,qx,qy,qz,qw\n0,0,1_7,0,0,0,0,1\n")
    with pytest.raises(TraceError, match=r"u.csv:2: field 'y': not a number: '1_7'"):
        read_trace(path)
    stats = SourceStats()
    with pytest.raises(TraceError, match="no samples"):
        read_trace(path, strict=False, stats=stats)
    assert stats.dropped["parse"] == 1


def test_a_byte_order_mark_is_accepted(tmp_path):
    path = tmp_path / "excel.csv"
    path.write_bytes(b"\xef\xbb\xbft,x,y,z,yaw,pitch,roll\r\n0,0,1.7,0,30,0,0\r\n"
                     b"0.5,0,1.7,0,40,0,0\r\n")
    poses = read_trace(path)
    assert [p.t for p in poses] == [0.0, 0.5]
    # and in the careful reader (a bad cell sends the file there)
    path.write_bytes(b"\xef\xbb\xbf# from Excel\nt,x,y,z,qx,qy,qz,qw\nnan_free,0,0,0,0,0,0,1\n")
    with pytest.raises(TraceError, match=r"excel.csv:3: field 't'"):
        read_trace(path)


def test_replay_between_huge_positions_stays_finite(tmp_path):
    path = tmp_path / "far.csv"
    path.write_text("t,x,y,z,qx,qy,qz,qw\n0,-1e308,0,1e308,0,0,0,1\n1,1e308,0,-1e308,0,0,0,1\n")
    src = TraceSource(path)
    for t in (0.25, 0.5, 0.75):
        p = src.sample(t).position
        assert np.isfinite(p).all()
        np.testing.assert_allclose(p[0], (2 * t - 1) * 1e308, rtol=1e-12)


def test_huge_quaternions_in_a_trace_normalise(tmp_path):
    path = tmp_path / "q.csv"
    path.write_text("t,x,y,z,qx,qy,qz,qw\n0,0,0,0,1e300,0,0,1e300\n1,0,0,0,1e-300,0,0,1e-300\n")
    poses = read_trace(path)
    for p in poses:
        np.testing.assert_allclose(p.orientation, (2 ** -0.5, 0, 0, 2 ** -0.5), rtol=1e-15)


def test_written_traces_read_back_bit_for_bit_through_the_fast_path(tmp_path, monkeypatch):
    rng = np.random.default_rng(5)
    poses = [Pose.make(i / 30, rng.normal(size=3), rng.normal(size=4),
                       None if i % 3 else rng.normal(size=3)) for i in range(500)]
    path = tmp_path / "w.csv"
    write_trace(path, poses)
    monkeypatch.setattr(trace_module, "_read_rows",
                        lambda *a, **k: pytest.fail("the careful reader ran"))
    back = read_trace_arrays(path)
    np.testing.assert_array_equal(back.position, np.array([p.position for p in poses]))
    np.testing.assert_array_equal(back.times, np.array([p.t for p in poses]))


# Cells pandas' C reader takes differently from Python's float (True → 1.0, whitespace,
# quotes, inf) or not at all, and rows of the wrong length (pandas fills a short row with
# NaN and cuts a long first row with only a warning).
ODD_CELLS = ["True", "false", "inf", "-Infinity", "nan", " 1.5", "1.5 ", '"2"', "1e400",
             "1e-400", "1.e5", "+.5", "0x1", "1d5", "١٢", "--1", "", " ", "1,5", "1 2", "#1"]


def _through_both(path, monkeypatch):
    """What the fast path and the careful reader each make of ``path``."""
    def outcome():
        try:
            a = read_trace_arrays(path)
        except TraceError as exc:
            return str(exc)
        return [a.times.tolist(), a.position.tolist(), a.orientation.tolist(),
                np.where(a.has_gaze[:, None], a.gaze, 0.0).tolist()]
    fast = outcome()
    with monkeypatch.context() as m:
        m.setattr(trace_module, "_fast_arrays", lambda *a: None)
        careful = outcome()
    return fast, careful


@pytest.mark.parametrize("cell", ODD_CELLS)
@pytest.mark.parametrize("column", [2, 9])          # y, and gy (gaze)
def test_odd_cells_read_as_the_careful_reader_reads_them(tmp_path, monkeypatch, cell, column):
    rows = [["0", "0", "1.7", "0", "0", "0", "0", "1", "0", "0", "-1"],
            ["0.5", "0", "1.7", "0", "0", "0", "0", "1", "0", "0", "-1"]]
    rows[1][column] = cell
    path = tmp_path / "odd.csv"
    path.write_text("t,x,y,z,qx,qy,qz,qw,gx,gy,gz\n" + "\n".join(map(",".join, rows)) + "\n")
    fast, careful = _through_both(path, monkeypatch)
    assert fast == careful


@pytest.mark.parametrize("lines", [
    ["0,0,1.7,0,0,0,0,1,0,0,-1,9,9,9", "1,0,1.7,0,0,0,0,1"],     # long first, short later
    ["0,0,1.7,0,0,0,0,1,0,0,-1", "1,0,1.7,0,0,0,0,1,0,0,-1,5"],  # one cell too many
    ["0,0,1.7,0,0,0,0,1,0,0,-1", "1,0,1.7,0,0,0,0,1"],           # gaze cells missing
    ["0,0,1.7,0,0,0,0,1,0,0,-1", "   ", "1,0,1.7,0,0,0,0,1,,,"],  # a blank-looking line
    ["0,0,1.7,0,0,0,0,1,0,0,-1", "# a note", "1,0,1.7,0,0,0,0,1,,,"],
    ["0,0,1.7,0,0,0,0,1,0,0,-1", "1,0,1.7,0,0,0,0,1,0,0,-1 # a note"],
    ["0,0,1.7,0,0,0,0,1,0,0,-1", ",,,,,,,,,,"],
])
def test_rows_of_the_wrong_shape_read_as_the_careful_reader_reads_them(tmp_path, monkeypatch,
                                                                       lines):
    path = tmp_path / "shape.csv"
    path.write_text("t,x,y,z,qx,qy,qz,qw,gx,gy,gz\n" + "\n".join(lines) + "\n")
    fast, careful = _through_both(path, monkeypatch)
    assert fast == careful


def test_a_long_row_at_a_chunk_boundary_is_refused(tmp_path, monkeypatch):
    """The first row of a later chunk one cell too long (pandas only warns there)."""
    monkeypatch.setattr(trace_module, "_CHUNK", 4096)
    header = "t,x,y,z,qx,qy,qz,qw\n"
    lines = [f"{i},0,1.7,0,0,0,0,1" for i in range(2000)]
    ends = np.cumsum([len(line) + 1 for line in lines])
    first = int(np.searchsorted(ends, 4096, side="right")) + 1   # the second chunk's first
    lines[first] += ",7"
    path = tmp_path / "long.csv"
    path.write_text(header + "\n".join(lines) + "\n")
    with pytest.raises(TraceError, match=rf"long.csv:{first + 2}: expected 8 fields, got 9"):
        read_trace_arrays(path)


def test_a_big_file_grows_its_arrays_without_losing_rows(tmp_path, monkeypatch):
    """Row lengths that change along the file (the capacity guess from the first chunk
    is too small) and a tiny chunk: every row is kept, in order."""
    monkeypatch.setattr(trace_module, "_CHUNK", 1024)
    lines = [f"{i},0,1.7,0,0,0,0,1" if i < 300 else
             f"{i}.000000000001,0.123456789,1.7,0.987654321,0,0,0,1" for i in range(3000)]
    path = tmp_path / "grow.csv"
    path.write_text("t,x,y,z,qx,qy,qz,qw\n" + "\n".join(lines) + "\n")
    monkeypatch.setattr(trace_module, "_read_rows",
                        lambda *a, **k: pytest.fail("the careful reader ran"))
    arrays = read_trace_arrays(path)
    assert len(arrays) == 3000
    np.testing.assert_array_equal(np.floor(arrays.times), np.arange(3000))
    assert arrays.position[2999].tolist() == [0.123456789, 1.7, 0.987654321]


@pytest.mark.parametrize("row, fields", [
    ("100,0,1.7,0,0,0,0,1,0,0,-1,7", 12),    # one cell too many (pandas warns on a first row)
    ("100,0,1.7,0,0,0,0,1", 8),              # the gaze cells missing (pandas fills in NaN)
])
@pytest.mark.parametrize("at", [99, 100, 101])   # around the start of pandas' second chunk
def test_a_row_of_the_wrong_length_at_a_chunk_of_rows_is_refused(tmp_path, monkeypatch, row,
                                                                   fields, at):
    monkeypatch.setattr(trace_module, "_CHUNK_ROWS", 100)
    lines = [f"{i},0,1.7,0,0,0,0,1,0,0,-1" for i in range(300)]
    lines[at] = row.replace("100", str(at), 1)
    path = tmp_path / "rows.csv"
    path.write_text("t,x,y,z,qx,qy,qz,qw,gx,gy,gz\n" + "\n".join(lines) + "\n")
    with pytest.raises(TraceError, match=rf"rows.csv:{at + 2}: expected 11 fields, got {fields}"):
        read_trace_arrays(path)


DEFECTS = [
    lambda c: c.__setitem__(2, "nan"), lambda c: c.__setitem__(3, "1_7"),
    lambda c: c.__setitem__(1, "abc"), lambda c: c.__setitem__(0, ""),
    lambda c: c.__setitem__(0, "0"),                          # time goes back
    lambda c: c.__setitem__(slice(4, 8), ["0"] * 4),           # zero quaternion
    lambda c: c.__setitem__(9, ""),                           # some gaze cells empty
    lambda c: c.__setitem__(slice(8, 11), ["0", "0", "0"]),    # zero gaze
    lambda c: c.append("5"), lambda c: c.pop(),               # long row, short row
    lambda c: c.__setitem__(2, '"1'),                         # unreadable
]


@pytest.mark.parametrize("seed", range(16))
def test_a_strict_read_gives_what_the_careful_reader_gives(tmp_path, monkeypatch, seed):
    """Checked block by block, the refused blocks read row by row: the same samples or the
    same first error, and the same counts, as a careful read of the whole file; with
    comments, blank and CRLF lines, a byte-order mark, duplicate times, several defects or
    none, blocks of a few rows."""
    rng = np.random.default_rng(seed)
    monkeypatch.setattr(trace_module, "_BLOCK", int(rng.integers(200, 3000)))
    n = 400
    rows = [[repr(i / 60)] + [repr(float(x)) for x in rng.normal(size=10)] for i in range(n)]
    defects = 0 if seed % 5 == 4 else int(rng.integers(1, 4))   # none: comments only
    for k in rng.choice(n, size=defects, replace=False):
        DEFECTS[int(rng.integers(len(DEFECTS)))](rows[k])
    if seed % 3 == 0:
        k = int(rng.integers(1, n))
        rows[k][0] = rows[k - 1][0]                               # a duplicate time
    lines = ["# head", "t,x,y,z,qx,qy,qz,qw,gx,gy,gz"] + [",".join(r) for r in rows]
    for k in sorted(rng.choice(len(lines), size=5, replace=False), reverse=True)[:-1]:
        lines.insert(int(k) + 2, "" if k % 2 else "# note")
    ends = ["\r\n" if seed % 2 and i % 7 == 0 else "\n" for i in range(len(lines))]
    path = tmp_path / "bad.csv"
    bom = b"\xef\xbb\xbf" if seed % 4 == 1 else b""
    path.write_bytes(bom + "".join(a + b for a, b in zip(lines, ends, strict=True)).encode())

    def outcome():
        stats = SourceStats()
        try:
            a = read_trace_arrays(path, stats=stats)
        except TraceError as exc:
            return str(exc), stats.received, stats.accepted
        return (np.concatenate([a.times, a.position.ravel(), a.orientation.ravel(),
                                np.where(a.has_gaze[:, None], a.gaze, 7.0).ravel()]).tolist(),
                stats.received, stats.accepted)

    assert _both_ways(path, monkeypatch, outcome)


def _both_ways(path, monkeypatch, outcome):
    """``outcome()`` through the strict read block by block (the fast path refusing the
    whole file, taking blocks) and through a careful read alone."""
    real_fast_arrays = trace_module._fast_arrays
    monkeypatch.setattr(trace_module, "_fast_arrays",     # a block's call has its length
                        lambda *a: real_fast_arrays(*a) if len(a) == 6 else None)
    calls = []
    real_strict_blocks = trace_module._strict_blocks
    monkeypatch.setattr(trace_module, "_strict_blocks",
                        lambda *a: calls.append(1) or real_strict_blocks(*a))
    found = outcome()
    assert calls
    monkeypatch.setattr(trace_module, "_strict_blocks", real_strict_blocks)
    with monkeypatch.context() as m:
        m.setattr(trace_module, "_strict_blocks", lambda *a: None)
        careful = outcome()
    assert found == careful, (found, careful)
    return True


@pytest.mark.parametrize("time", ["0.5", "same"])           # earlier; the same as before
def test_a_time_out_of_order_first_in_a_block_names_the_line_before(tmp_path, monkeypatch,
                                                                     time):
    """The line of the last good time comes from the block before (blank lines at its end)."""
    monkeypatch.setattr(trace_module, "_BLOCK", 100)
    for k in range(20, 30):
        lines = [f"{i},0,1.7,0,0,0,0,1" for i in range(60)]
        lines[k] = lines[k].replace(f"{k},", f"{k - 1}," if time == "same" else "0.5,", 1)
        lines.insert(k, "")                                   # a blank line before it
        path = tmp_path / f"order{k}.csv"
        path.write_text("t,x,y,z,qx,qy,qz,qw\n" + "\n".join(lines) + "\n")

        def outcome(path=path):
            with pytest.raises(TraceError) as err:
                read_trace_arrays(path)
            return str(err.value)
        assert _both_ways(path, monkeypatch, outcome)
        assert f"on line {k + 1}" in outcome()


def test_a_late_error_in_a_big_file_is_found_without_reading_it_all_carefully(tmp_path,
                                                                              monkeypatch):
    """Only the block holding the bad row goes through the row-by-row checks."""
    monkeypatch.setattr(trace_module, "_BLOCK", 4096)
    lines = [f"{i},0,1.7,0,0,0,0,1" for i in range(5000)] + ["5000,0,1.7,0,0,0,0"]
    path = tmp_path / "late.csv"
    path.write_text("t,x,y,z,qx,qy,qz,qw\n" + "\n".join(lines) + "\n")
    rows_read = []
    real_parse_row = trace_module._parse_row
    monkeypatch.setattr(trace_module, "_parse_row",
                        lambda *a: rows_read.append(1) or real_parse_row(*a))
    with pytest.raises(TraceError, match=r"late.csv:5002: expected 8 fields, got 7"):
        read_trace_arrays(path)
    assert 0 < len(rows_read) < 4096 / 18 + 2          # at most one block's rows


def test_text_that_is_not_utf8_deep_in_a_big_file_names_its_line(tmp_path):
    text = messy_rows(4000).encode()
    lines = text.split(b"\n")
    lines[3001] = lines[3001][:7] + b"\xff" + lines[3001][7:]   # a Latin-1 byte mid-row
    path = tmp_path / "t.csv"
    path.write_bytes(b"\n".join(lines))
    with pytest.raises(TraceError, match="not UTF-8 text") as info:
        read_trace(path)
    assert info.value.line == 3002
    assert "position 7" in str(info.value)
