"""Output sets: published at once, old set kept on failure, dead runs' staging swept,
never a live run's; SIGTERM/SIGHUP clean up like Ctrl-C. Real files, real signals, a
real second process holding a lock."""

import os
import signal
import subprocess
import sys

import pytest

from lightamp.cli import signals_as_interrupt
from lightamp.scenarios.outputs import OutputError, container_of, output_set, sweep

NAMES = ("a.txt", "b.txt")


def publish(out, text):
    with output_set(out, NAMES) as stage:
        for n in NAMES:
            (stage / n).write_text(f"{text} {n}")


def contents(out):
    return {p.name: p.read_text() for p in out.iterdir()}


def test_a_set_replaces_the_old_one_whole(tmp_path):
    out = tmp_path / "out"
    publish(out, "old")
    assert out.is_symlink() and contents(out) == {"a.txt": "old a.txt", "b.txt": "old b.txt"}
    resolved = out.resolve()
    publish(out, "new")
    assert contents(out) == {"a.txt": "new a.txt", "b.txt": "new b.txt"}
    assert not resolved.exists()                       # the old set was swept
    assert [p.name for p in container_of(out).iterdir() if p.is_dir()] == [out.resolve().name]


def test_a_failure_half_way_leaves_the_old_set(tmp_path):
    """The issue's case: the run fails after some files are written (there, a folder
    stood where the last file had to go): nothing of the new set may show."""
    out = tmp_path / "out"
    publish(out, "old")
    with pytest.raises(OSError), output_set(out, NAMES) as stage:
        (stage / "a.txt").write_text("new")
        (stage / "b.txt").mkdir()
        (stage / "b.txt").write_text("new")           # IsADirectoryError
    assert contents(out) == {"a.txt": "old a.txt", "b.txt": "old b.txt"}
    assert len([p for p in container_of(out).iterdir() if p.is_dir()]) == 1


def test_a_missing_file_is_not_published(tmp_path):
    out = tmp_path / "out"
    publish(out, "old")
    with pytest.raises(OutputError, match="b.txt was not written"), \
            output_set(out, NAMES) as stage:
        (stage / "a.txt").write_text("new")
    assert contents(out)["a.txt"] == "old a.txt"


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_sigterm_and_sighup_clean_up_like_ctrl_c(tmp_path, sig):
    out = tmp_path / "out"
    publish(out, "old")
    with pytest.raises(KeyboardInterrupt, match=signal.Signals(sig).name):
        with signals_as_interrupt(), output_set(out, NAMES) as stage:
            (stage / "a.txt").write_text("new")
            os.kill(os.getpid(), sig)
    assert contents(out) == {"a.txt": "old a.txt", "b.txt": "old b.txt"}
    box = container_of(out)
    assert sorted(p.name for p in box.iterdir() if p.is_dir()) == [out.resolve().name]
    assert signal.getsignal(sig) is signal.SIG_DFL or callable(signal.getsignal(sig))


def test_a_dead_runs_staging_is_swept_a_live_ones_never(tmp_path):
    out = tmp_path / "out"
    publish(out, "old")
    box = container_of(out)
    # dead: a stage and its lock file, nobody holding the lock (SIGKILLed run)
    (box / "set-dead").mkdir()
    (box / "set-dead" / "a.txt").write_text("partial")
    (box / "set-dead.lock").write_text("")
    # live: a second process holds the lock of its stage
    (box / "set-live").mkdir()
    (box / "set-live.lock").write_text("")
    holder = subprocess.Popen(
        [sys.executable, "-c",
         "import fcntl, os, sys, time\n"
         f"fd = os.open({str(box / 'set-live.lock')!r}, os.O_RDWR)\n"
         "fcntl.flock(fd, fcntl.LOCK_EX)\n"
         "print('locked', flush=True)\n"
         "sys.stdin.read()\n"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        removed = sweep(out)
        assert [p.name for p in removed] == ["set-dead"]
        assert (box / "set-live").is_dir() and not (box / "set-dead.lock").exists()
        publish(out, "new")                            # a run also sweeps at its start
        assert (box / "set-live").is_dir()
    finally:
        holder.stdin.close()
        holder.wait(10)
    assert [p.name for p in sweep(out)] == ["set-live"]
    assert contents(out) == {"a.txt": "new a.txt", "b.txt": "new b.txt"}


def test_other_files_in_out_are_carried_over(tmp_path):
    out = tmp_path / "out"
    publish(out, "old")
    (out / "scene.png").write_bytes(b"png")
    publish(out, "new")
    assert (out / "scene.png").read_bytes() == b"png"


def test_an_old_real_folder_is_adopted_with_its_debris_swept(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "a.txt").write_text("from before")
    (out / "notes.md").write_text("mine")
    (out / ".lightamp-demo-x1y2").mkdir()               # the old layout's staging debris
    (out / ".lightamp-demo-x1y2" / "helicopter.mp4").write_bytes(b"half")
    publish(out, "new")
    assert contents(out) == {"a.txt": "new a.txt", "b.txt": "new b.txt", "notes.md": "mine"}


def test_a_folder_with_subfolders_is_refused_untouched(tmp_path):
    home = tmp_path / "home"
    (home / "projects").mkdir(parents=True)
    with pytest.raises(OutputError, match=r"holds folders \(e.g. projects\)") as err:
        publish(home, "x")
    assert "\n" not in str(err.value)
    assert home.is_dir() and not home.is_symlink() and (home / "projects").is_dir()


def test_a_file_in_the_way_is_named(tmp_path):
    (tmp_path / "out").write_text("x")
    with pytest.raises(OutputError, match="out is a file"):
        publish(tmp_path / "out", "x")


@pytest.mark.parametrize("hidden", [True, False])
def test_a_full_disk_names_the_file_as_the_user_sees_it(tmp_path, hidden):
    import errno

    from lightamp.scenarios.outputs import writing

    out = tmp_path / "out"
    staged = container_of(out) / "set-x" / "metrics.csv"
    with pytest.raises(OSError) as err, writing(out / "metrics.csv"):
        raise OSError(errno.ENOSPC, "No space left on device", *([str(staged)] if hidden else []))
    assert err.value.filename == str(out / "metrics.csv")
    assert err.value.errno == errno.ENOSPC
