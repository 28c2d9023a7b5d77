"""Publishing a set of output files all at once: a reader sees the old set or the new one.

``out/`` is a symbolic link to one set folder kept beside it, in ``.out.lightamp/``.
A run writes its files into a new staging folder there (held with an ``flock`` for as
long as the run lives), then swaps the link in one ``rename``, which is atomic: the
folder ``out/`` resolves to always holds one complete set. Files in ``out/`` that are
not part of the set (a ``scene.png`` from ``render-scene``) are carried over.

A run that dies (SIGKILL, power loss) leaves its staging folder behind; the next run
sweeps every folder whose lock no live process holds and that ``out/`` does not point to.
A real folder ``out/`` from before (holding only plain files) is moved into place as the
first set; a folder holding sub-folders is refused, so a mistaken ``--out ~`` moves
nothing.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import secrets
import shutil
import time
from collections.abc import Iterable, Iterator
from pathlib import Path

LOCK_SUFFIX = ".lock"
#: A folder in the container older than this with no lock file at all is debris.
_ORPHAN_AGE_S = 600.0


class OutputError(OSError):
    """The output folder cannot be used; the message names it and what is allowed."""


def container_of(out_dir: Path) -> Path:
    """Where the sets behind ``out_dir`` live: ``.NAME.lightamp`` beside it."""
    return out_dir.parent / f".{out_dir.name}.lightamp"


def _try_lock(path: Path) -> int | None:
    """An fd holding an exclusive flock on ``path``, or ``None`` if a live process holds
    it (or it vanished)."""
    try:
        fd = os.open(path, os.O_RDWR)
    except FileNotFoundError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return None
    return fd


def _current(out_dir: Path) -> str | None:
    """The set folder's name ``out_dir`` links to, or ``None``."""
    try:
        return Path(os.readlink(out_dir)).name
    except OSError:
        return None


def sweep(out_dir: Path) -> list[Path]:
    """Remove staging folders and old sets no live run holds; returns what was removed.

    A folder is removed only if its lock is free (its run is dead or done) *and*
    ``out_dir`` does not point to it (the lock is checked first: a run that finished has
    already swapped the link).
    """
    box = container_of(Path(out_dir))
    removed: list[Path] = []
    if not box.is_dir():
        return removed
    for entry in sorted(box.iterdir()):
        if entry.name.endswith(LOCK_SUFFIX) or not entry.is_dir() or entry.is_symlink():
            continue
        lock = box / (entry.name + LOCK_SUFFIX)
        fd = None
        if lock.exists():
            fd = _try_lock(lock)
            if fd is None:
                continue                            # a live run holds it
        elif time.time() - entry.stat().st_mtime < _ORPHAN_AGE_S:
            continue                                # being created this instant, maybe
        try:
            if entry.name == _current(out_dir):
                continue
            shutil.rmtree(entry, ignore_errors=True)
            removed.append(entry)
            lock.unlink(missing_ok=True)
        finally:
            if fd is not None:
                os.close(fd)
    for lock in box.glob(f"*{LOCK_SUFFIX}"):        # locks whose folder is gone
        if not (box / lock.name.removesuffix(LOCK_SUFFIX)).exists():
            fd = _try_lock(lock)
            if fd is not None:
                lock.unlink(missing_ok=True)
                os.close(fd)
    return removed


def _adopt(out_dir: Path, box: Path) -> None:
    """Turn a real folder ``out_dir`` (from before sets existed) into the first set."""
    entries = list(out_dir.iterdir())
    nested = [e for e in entries if e.is_dir() and not e.name.startswith(".lightamp-demo-")]
    if nested:
        raise OutputError(f"output folder {out_dir} holds folders (e.g. "
                          f"{nested[0].name}); give a new or empty folder, or one that "
                          f"holds only files")
    for e in entries:                   # staging debris of the old one-folder layout
        if e.is_dir():
            shutil.rmtree(e, ignore_errors=True)
    name = f"set-adopted-{os.getpid()}-{secrets.token_hex(4)}"
    os.rename(out_dir, box / name)
    _link(out_dir, box, name)


def _link(out_dir: Path, box: Path, name: str) -> None:
    """Point ``out_dir`` at ``box/name`` in one atomic rename."""
    tmp = out_dir.parent / f".{out_dir.name}.link-{os.getpid()}-{secrets.token_hex(4)}"
    os.symlink(os.path.relpath(box / name, out_dir.parent), tmp)
    try:
        os.replace(tmp, out_dir)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


@contextlib.contextmanager
def output_set(out_dir: Path, names: Iterable[str],
               owned: Iterable[str] = ()) -> Iterator[Path]:
    """``with output_set(out, names) as stage:`` write the files ``names`` into ``stage``
    (a list the block may extend); on a normal exit they replace ``out``'s set in one
    step, on an error or Ctrl-C (the ``lightamp`` command turns SIGTERM and SIGHUP into
    Ctrl-C) ``out`` is left as it was and the stage is removed.

    Files of the old set that are neither ``names`` nor ``owned`` (files some runs of the
    same producer write) are carried over. Raises :class:`OutputError` (one line, naming
    the folder) if ``out`` cannot be used.
    """
    out_dir = Path(out_dir)
    box = container_of(out_dir)
    try:
        out_dir.parent.mkdir(parents=True, exist_ok=True)
        box.mkdir(exist_ok=True)
        sweep(out_dir)
        if out_dir.exists() and not out_dir.is_symlink():
            if not out_dir.is_dir():
                raise OutputError(f"output folder {out_dir} is a file; give "
                                  f"a folder")
            _adopt(out_dir, box)
        name = f"set-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}-{secrets.token_hex(4)}"
        lock_path = box / (name + LOCK_SUFFIX)
        fd = os.open(lock_path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644)
        fcntl.flock(fd, fcntl.LOCK_EX)
        stage = box / name
        stage.mkdir()
    except OutputError:
        raise
    except OSError as exc:
        raise OutputError(f"output folder {out_dir} is not "
                          f"writable: {exc.strerror or exc}") from None
    published = False
    try:
        yield stage
        required = list(names)                # read now: the block may have added some
        missing = [n for n in required if not (stage / n).is_file()]
        if missing:
            raise OutputError(f"{out_dir}: {missing[0]} was not written")
        _carry_over(out_dir, stage, {*required, *owned})
        _link(out_dir, box, name)
        published = True
    finally:
        if not published:
            shutil.rmtree(stage, ignore_errors=True)
            lock_path.unlink(missing_ok=True)
        os.close(fd)                # a published set keeps its (free) lock file
        if published:
            with contextlib.suppress(OSError):
                sweep(out_dir)                      # the set it replaced


@contextlib.contextmanager
def writing(shown: Path) -> Iterator[None]:
    """An ``OSError`` inside the block (a full disk) names ``shown``: the file as the user
    will see it, not its staging copy (whose folder is an implementation detail)."""
    try:
        yield
    except OSError as exc:
        if exc.filename and container_of(Path(shown).parent).name not in str(exc.filename):
            raise
        raise OSError(exc.errno, exc.strerror or str(exc), str(shown)) from None


def _carry_over(out_dir: Path, stage: Path, names: set[str]) -> None:
    """Hard-link the current set's other files (not ``names``, the set's own) into the
    new stage."""
    if not out_dir.is_symlink():
        return
    for entry in out_dir.iterdir():
        if entry.name in names or (stage / entry.name).exists():
            continue
        try:
            if entry.is_dir():
                shutil.copytree(entry, stage / entry.name, copy_function=os.link)
            else:
                os.link(entry, stage / entry.name)
        except OSError:
            if entry.is_dir():
                shutil.copytree(entry, stage / entry.name, dirs_exist_ok=True)
            else:
                shutil.copy2(entry, stage / entry.name)
