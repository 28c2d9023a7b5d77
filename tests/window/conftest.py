"""Fixtures: a real X server (Xvfb) for the window tests, and XTest to send it real input.

``xvfb`` (session) starts ``Xvfb`` on a display number it picks itself (``-displayfd``),
waits at most ``START_TIMEOUT_S`` for it and kills it after the session; ``display`` points
``DISPLAY`` at it for one test; ``xinput`` opens an XTest connection to it. Without the
``Xvfb`` binary (or ``libXtst``, for ``xinput``) these tests fail, saying so;
``scripts/ensure-xvfb.sh`` (run by ``make test``) installs both.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import select
import shutil
import subprocess
import time

import pytest

from lightamp.scenarios import load_config

START_TIMEOUT_S = 10.0

#: 160×120 per eye (a 320×120 window); the helicopter passes the window at 0.5 s.
SMALL = {"display.width": 160, "display.height": 120, "helicopter.front_time": 0.5}


def _unavailable(why: str) -> None:
    pytest.fail(f"{why} (run scripts/ensure-xvfb.sh)")


@pytest.fixture(scope="session")
def xvfb():
    """The ``DISPLAY`` string (``":N"``) of a private Xvfb, 1280×800×24, no TCP."""
    binary = shutil.which("Xvfb")
    if binary is None:
        _unavailable("the Xvfb binary is missing (Debian: apt-get install xvfb)")
    read_fd, write_fd = os.pipe()
    proc = subprocess.Popen([binary, "-displayfd", str(write_fd), "-screen", "0",
                             "1280x800x24", "-nolisten", "tcp", "-noreset"],
                            pass_fds=(write_fd,), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    os.close(write_fd)
    number = b""
    deadline = time.monotonic() + START_TIMEOUT_S
    try:
        while not number.endswith(b"\n") and time.monotonic() < deadline:
            ready, _, _ = select.select([read_fd], [], [], max(0.0, deadline - time.monotonic()))
            if not ready:
                break
            chunk = os.read(read_fd, 16)
            if not chunk:       # Xvfb exited
                break
            number += chunk
    finally:
        os.close(read_fd)
    if not number.strip().isdigit():
        proc.kill()
        _, err = proc.communicate(timeout=5)
        pytest.fail(f"Xvfb did not start within {START_TIMEOUT_S} s: "
                    f"{err.decode(errors='replace')[-500:]}")
    try:
        yield f":{int(number)}"
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)
        proc.stderr.close()


@pytest.fixture
def display(xvfb, monkeypatch):
    """``DISPLAY`` set to the session's Xvfb (and no Wayland) for one test."""
    monkeypatch.setenv("DISPLAY", xvfb)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    return xvfb


@pytest.fixture
def small_config():
    return load_config(None, SMALL)


class XInput:
    """Real keyboard and mouse events into an X server through the XTest extension."""

    KEYSYMS = {"space": 0x20, "t": 0x74, "h": 0x68, "p": 0x70, "w": 0x77, "Escape": 0xFF1B}

    def __init__(self, display: str) -> None:
        x11_name, xtst_name = ctypes.util.find_library("X11"), ctypes.util.find_library("Xtst")
        if not x11_name or not xtst_name:
            _unavailable("libX11 / libXtst are missing (Debian: apt-get install libxtst6)")
        self.x11, self.xtst = ctypes.CDLL(x11_name), ctypes.CDLL(xtst_name)
        x, t, ptr = self.x11, self.xtst, ctypes.c_void_p
        x.XOpenDisplay.restype, x.XOpenDisplay.argtypes = ptr, [ctypes.c_char_p]
        x.XCloseDisplay.argtypes = x.XFlush.argtypes = x.XDefaultRootWindow.argtypes = [ptr]
        x.XDefaultRootWindow.restype = ctypes.c_ulong
        x.XKeysymToKeycode.argtypes = [ptr, ctypes.c_ulong]
        x.XFetchName.argtypes = [ptr, ctypes.c_ulong, ctypes.POINTER(ctypes.c_char_p)]
        x.XFree.argtypes = [ctypes.c_void_p]
        x.XGetInputFocus.argtypes = [ptr, ctypes.POINTER(ctypes.c_ulong),
                                     ctypes.POINTER(ctypes.c_int)]
        t.XTestFakeKeyEvent.argtypes = [ptr, ctypes.c_uint, ctypes.c_int, ctypes.c_ulong]
        t.XTestFakeRelativeMotionEvent.argtypes = [ptr, ctypes.c_int, ctypes.c_int,
                                                   ctypes.c_ulong]
        self.dpy = x.XOpenDisplay(display.encode())
        if not self.dpy:
            pytest.fail(f"cannot open X display {display} for XTest")
        self.root = x.XDefaultRootWindow(self.dpy)

    def focused_window(self) -> int:
        """The X window with the keyboard focus, 0 when none (or the root, or PointerRoot)."""
        focus, revert = ctypes.c_ulong(), ctypes.c_int()
        self.x11.XGetInputFocus(self.dpy, ctypes.byref(focus), ctypes.byref(revert))
        return 0 if focus.value in (0, 1, self.root) else int(focus.value)

    def wait_for_focus(self, timeout_s: float = 15.0) -> bool:
        """Wait (bounded) until some window has the keyboard focus."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.focused_window():
                return True
            time.sleep(0.05)
        return False

    def focused_title(self) -> str:
        """The title (WM_NAME) of the focused window, "" when none."""
        win = self.focused_window()
        name = ctypes.c_char_p()
        if not win or not self.x11.XFetchName(self.dpy, win, ctypes.byref(name)):
            return ""
        text = (name.value or b"").decode(errors="replace")
        self.x11.XFree(name)
        return text

    def wait_for_title(self, text: str, timeout_s: float = 15.0) -> bool:
        """Wait (bounded) until the focused window's title contains ``text``."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if text in self.focused_title():
                return True
            time.sleep(0.05)
        return False

    def key(self, name: str, down: bool) -> None:
        code = self.x11.XKeysymToKeycode(self.dpy, self.KEYSYMS[name])
        self.xtst.XTestFakeKeyEvent(self.dpy, code, int(down), 0)
        self.x11.XFlush(self.dpy)

    def tap(self, name: str) -> None:
        self.key(name, True)
        self.key(name, False)

    def move(self, dx: int, dy: int) -> None:
        """Move the pointer by ``(dx, dy)`` pixels (+x right, +y down)."""
        self.xtst.XTestFakeRelativeMotionEvent(self.dpy, dx, dy, 0)
        self.x11.XFlush(self.dpy)

    def close(self) -> None:
        if self.dpy:
            self.x11.XCloseDisplay(self.dpy)
            self.dpy = None


@pytest.fixture
def xinput(display):
    """An :class:`XInput` on the test's Xvfb."""
    x = XInput(display)
    yield x
    x.close()
