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
