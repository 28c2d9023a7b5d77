"""Shared fixtures: a real headless OpenGL context (EGL; Mesa llvmpipe here, a GPU elsewhere).

Without OpenGL the GL tests fail, saying what to install (``make test`` installs Mesa's EGL
through ``scripts/ensure-egl.sh``): the suite never passes with its GL tests left out. A skip
from anywhere is reported as a failure, but for the OpenXR runtime test's ``no OpenXR
runtime`` on a machine without one.
"""

import dataclasses

import pytest

from lightamp.render import Renderer, RenderError, RenderOptions, create_headless_context

_OPTIONS = {f.name for f in dataclasses.fields(RenderOptions)}


@pytest.fixture(scope="session")
def gl_ctx():
    """One moderngl context for the whole session, released at its end."""
    try:
        ctx = create_headless_context()
    except RenderError as exc:
        pytest.fail(f"no OpenGL context (run scripts/ensure-egl.sh): {exc}")
    yield ctx
    ctx.release()


@pytest.fixture
def make_renderer(gl_ctx):
    """``make_renderer(w, h, **kwargs)``: renderers on the shared context, closed after.
    Keywords that are :class:`RenderOptions` fields (``light_culling=False``, …) go into
    its ``options``."""
    made = []

    def make(width, height, **kwargs):
        kwargs.setdefault("ctx", gl_ctx)
        options = {k: kwargs.pop(k) for k in list(kwargs) if k in _OPTIONS}
        r = Renderer(width, height, options=RenderOptions(**options), **kwargs)
        made.append(r)
        return r

    yield make
    for r in made:
        r.close()


#: The one reason a test may be skipped for (the OpenXR runtime test, on a machine without).
ALLOWED_SKIP = "no OpenXR runtime"


def _skip_reason(report) -> str:
    longrepr = report.longrepr
    return str(longrepr[2] if isinstance(longrepr, tuple) and len(longrepr) == 3 else longrepr)


def _fail_a_skip(report) -> None:
    """Turn a skipped report into a failure unless it is the allowed one: a missing
    dependency must fail, saying what to install, never pass as a skip."""
    if report.skipped and not hasattr(report, "wasxfail"):
        reason = _skip_reason(report)
        if ALLOWED_SKIP not in reason:
            report.outcome = "failed"
            report.longrepr = f"skipped, and tests must not skip: {reason}"


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item, call):
    report = yield
    _fail_a_skip(report)
    return report


@pytest.hookimpl(wrapper=True)
def pytest_make_collect_report(collector):
    report = yield
    _fail_a_skip(report)
    return report


def pytest_collection_modifyitems(config, items):
    """Run the window tests (GLX on Xvfb) before anything makes an EGL context.

    With Mesa, a GLX context made after an EGL one in the same process fails
    (``X_GLXMakeCurrent: BadAccess``, and Xlib then exits the process); GLX first, then
    EGL, works. A real ``lightamp view`` makes only its window's context.
    """
    items.sort(key=lambda item: "tests/window/" not in item.nodeid.replace("\\", "/"))


def free_udp_port(tries=200):
    """A UDP port free on 127.0.0.1 for a receiver the test starts later (a subprocess).

    Picked at random below the OS's ephemeral range, so no socket the OS numbers itself
    (bound to port 0, or sending unbound: ours, other tests', other programs') can take it
    in the meantime, as one it had handed out and got back could be; a port in use is
    skipped for another.
    """
    import random
    import socket
    from pathlib import Path

    try:   # Linux; elsewhere the IANA dynamic range (macOS, Windows) starts at 49152
        low = int(Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        low = 49152
    ports = range(10_000 if low > 11_000 else 1024, low)
    for _ in range(tries if len(ports) > 0 else 0):
        port = random.choice(ports)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            try:
                probe.bind(("127.0.0.1", port))
            except OSError:
                continue
        return port
    pytest.fail(f"no free UDP port on 127.0.0.1 below {low} in {tries} tries")


@pytest.fixture
def opentrack_sender():
    """``with opentrack_sender(yaw=…) as port:`` a loopback OpenTrack tracker on ``port``.

    A thread sends one 48-byte datagram every 10 ms to 127.0.0.1:``port`` (x, y, z in cm,
    yaw, pitch, roll in degrees), at most ``max_datagrams`` (bounded in count and time),
    until the block ends.
    """
    import contextlib
    import socket
    import threading

    from lightamp.tracking import send_opentrack

    @contextlib.contextmanager
    def sender(x=0.0, y=0.0, z=0.0, yaw=0.0, pitch=0.0, roll=0.0, *, max_datagrams=3000):
        port = free_udp_port()
        stop = threading.Event()

        def run():
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                s.bind(("127.0.0.1", 0))
                for _ in range(max_datagrams):
                    if stop.is_set():
                        break
                    send_opentrack(s, ("127.0.0.1", port), x, y, z, yaw, pitch, roll)
                    stop.wait(0.01)

        thread = threading.Thread(target=run, daemon=True)
        thread.start()
        try:
            yield port
        finally:
            stop.set()
            thread.join(timeout=5)

    return sender
