"""The CLI's one error path: foreseeable errors are one line naming the item and what is
allowed; anything else is one line saying where the traceback went; never a traceback
unless --debug. Real commands through click, real files, real rendering."""

import errno
import os
import re
from pathlib import Path

import pytest
from click.testing import CliRunner

import lightamp.core
from lightamp.cli import main


def run(*args: str, **env: str):
    result = CliRunner().invoke(main, list(args), catch_exceptions=False, env=env or None)
    return result


def error_lines(result) -> list[str]:
    return [ln for ln in result.output.splitlines() if ln.startswith("Error:")]


def assert_one_error_line(result, *fragments: str, code: int = 1) -> str:
    assert result.exit_code == code, result.output
    assert "Traceback" not in result.output
    lines = error_lines(result)
    assert len(lines) == 1, result.output
    for f in fragments:
        assert f in lines[0], lines[0]
    return lines[0]


@pytest.mark.parametrize("option, value", [("--duration", "inf"), ("--duration", "nan"),
                                           ("--rate", "nan"), ("--rate", "inf"),
                                           ("--rate", "-1"), ("--duration", "1e9"),
                                           ("--rate", "1e9")])
def test_record_refuses_non_finite_and_unbounded_values(tmp_path, option, value):
    result = run("record", str(tmp_path / "x.csv"), "--source", "still", option, value)
    line = assert_one_error_line(result, option, "finite number", code=2)
    assert "≤" in line
    assert not (tmp_path / "x.csv").exists()


def test_record_refuses_more_poses_than_a_recording_may_hold(tmp_path):
    result = run("record", str(tmp_path / "x.csv"), "--source", "still",
                 "--duration", "86400", "--rate", "1000")
    assert_one_error_line(result, "86,400,001 poses", "at most 1,000,000")


def test_record_prints_the_drop_counts(tmp_path, opentrack_sender):
    with opentrack_sender(yaw=30.0, max_datagrams=200) as port:
        result = run("record", str(tmp_path / "live.csv"), "--source",
                     f"opentrack:127.0.0.1:{port}", "--duration", "0.3", "--rate", "20")
    assert result.exit_code == 0, result.output
    assert re.search(r"opentrack 127\.0\.0\.1:\d+: received \d+, accepted \d+", result.output)


@pytest.mark.parametrize("args, fragments", [
    (["--size", "20000x20000"], ["20000×20000", "each side ≤"]),
    (["--samples", "4096"], ["samples 4096", "allowed: 0…"]),
    (["--size", "big"], ["--size", "WIDTHxHEIGHT", "'big'"]),
    (["--size", "0x10"], ["--size", "≥ 1"]),
])
def test_render_scene_sizes_beyond_the_gl_are_one_line(tmp_path, gl_ctx, args, fragments):
    out = tmp_path / "o.png"
    result = run("render-scene", str(out), *args)
    assert_one_error_line(result, *fragments)
    assert not out.exists()


def test_a_full_disk_names_the_file(tmp_path, monkeypatch):
    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    out = tmp_path / "head.csv"
    result = run("record", str(out), "--source", "still", "--duration", "0.1",
                 "--rate", "10")
    assert_one_error_line(result, f"{out}: No space left on device")
    assert list(tmp_path.iterdir()) == []          # no temporary file behind


class _Broken(dict):
    def values(self):
        raise ZeroDivisionError("a bug somewhere")


def test_an_unforeseen_error_is_one_line_with_where_the_traceback_went(monkeypatch):
    monkeypatch.setattr(lightamp.core, "PROFILES", _Broken())
    result = run("profiles")
    line = assert_one_error_line(result, "unexpected ZeroDivisionError: a bug somewhere",
                                 "--debug")
    log = Path(re.search(r"traceback is in (\S+);", line).group(1))
    try:
        text = log.read_text()
        assert "Traceback" in text and "ZeroDivisionError" in text
    finally:
        log.unlink()


def test_debug_shows_the_traceback(monkeypatch):
    monkeypatch.setattr(lightamp.core, "PROFILES", _Broken())
    result = run("--debug", "profiles")
    assert result.exit_code == 1
    assert "Traceback" in result.output and "ZeroDivisionError" in result.output
    log = Path(re.search(r"traceback is in (\S+);", result.output).group(1))
    log.unlink()


def test_a_multi_line_message_becomes_one_line(tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[lamp]\nc9 = 1\nc8 = 2\n[video]\nfps = 'x'\n")
    result = run("demo", "--config", str(cfg), "--out", str(tmp_path / "o"))
    line = assert_one_error_line(result, "bad.toml", "3 problems", "lamp.c9", "video.fps")
    assert "allowed" in line
