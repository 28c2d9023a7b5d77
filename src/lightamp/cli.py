"""The ``lightamp`` command: demo, view, record, render-scene, profiles, check-flashes.

The top of the layer cake: it parses arguments, opens sources and hands over to the
scenario, tracking and render packages, which it imports only when a command needs them.
Bad input ends in one ``Error: ...`` line and exit status 1, never a traceback.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import signal
import sys
import tempfile
import threading
import tomllib
import traceback
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import click

DEFAULT_OPENTRACK = "127.0.0.1:4242"


def _parse_sets(pairs: tuple[str, ...]) -> dict[str, Any]:
    """``key.path=value`` pairs; values are read as TOML (``10``, ``true``, ``"v8"``)."""
    out: dict[str, Any] = {}
    for pair in pairs:
        key, sep, raw = pair.partition("=")
        if not sep or not key.strip():
            raise click.BadParameter(f"{pair!r}: expected KEY=VALUE, e.g. video.fps=10",
                                     param_hint="--set")
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw
        out[key.strip()] = value
    return out


def one_line(exc: BaseException) -> str:
    """An exception as one line: an OSError names its file, newlines become "; "."""
    if isinstance(exc, OSError) and exc.filename and exc.strerror:
        text = f"{exc.filename}: {exc.strerror}"
    else:
        text = str(exc) or type(exc).__name__
    return "; ".join(part.strip() for part in text.splitlines() if part.strip())


def _fail(exc: Exception) -> click.ClickException:
    return click.ClickException(one_line(exc))


#: Errors a user can cause (bad input, files, the machine): one line, no traceback. Of
#: the RuntimeErrors only lightamp's own (RenderError, NoDisplayError, XrError) count:
#: a bare RuntimeError from elsewhere is a bug.
FORESEEN: tuple[type[BaseException], ...] = (ValueError, OSError)


def foreseen(exc: BaseException) -> bool:
    """Whether ``exc`` is an error a user can cause (see :data:`FORESEEN`)."""
    return isinstance(exc, FORESEEN) or (
        isinstance(exc, RuntimeError) and type(exc).__module__.startswith("lightamp."))


class FiniteFloat(click.ParamType):
    """A finite number in ``(lo, hi]`` (``lo`` excluded); inf and nan are refused."""

    name = "number"

    def __init__(self, lo: float, hi: float) -> None:
        self.lo, self.hi = lo, hi

    def convert(self, value: Any, param: click.Parameter | None,
                ctx: click.Context | None) -> float:
        try:
            x = float(value)
        except (TypeError, ValueError):
            self.fail(f"{value!r} is not a number", param, ctx)
        if not (math.isfinite(x) and self.lo < x <= self.hi):
            self.fail(f"{value!r} is outside the allowed range: a finite number > {self.lo:g} "
                      f"and ≤ {self.hi:g}", param, ctx)
        return x


class LightampGroup(click.Group):
    """The command group with one error path for every command (and those added later):
    click's usage errors as click prints them (exit 2); foreseeable errors
    (:data:`FORESEEN`) as one ``Error:`` line (exit 1); Ctrl-C/SIGTERM as ``Error:
    interrupted`` (exit 130); anything else as one line saying where the full traceback
    was written (exit 1). ``--debug`` (or ``LIGHTAMP_DEBUG=1``) also prints tracebacks.
    Log warnings go above any progress bar, one line each."""

    def invoke(self, ctx: click.Context) -> Any:
        from tqdm.contrib.logging import logging_redirect_tqdm

        _setup_logging()
        try:
            with signals_as_interrupt(), \
                    logging_redirect_tqdm(loggers=[logging.getLogger("lightamp")]):
                return super().invoke(ctx)
        except (click.exceptions.ClickException, click.exceptions.Exit,
                click.exceptions.Abort):
            raise
        except KeyboardInterrupt:
            _debug_traceback(ctx)
            click.echo("Error: interrupted", err=True)
            ctx.exit(130)
        except Exception as exc:  # noqa: BLE001 - the one place that catches everything
            if foreseen(exc):
                _debug_traceback(ctx)
                raise click.ClickException(one_line(exc)) from None
            where = _save_traceback()
            _debug_traceback(ctx)
            raise click.ClickException(
                f"unexpected {type(exc).__name__}: {one_line(exc)} (a bug: the full "
                f"traceback is in {where}; --debug prints it)") from None


def _raise_interrupt(signum: int, _frame: object) -> None:
    raise KeyboardInterrupt(signal.Signals(signum).name)


@contextlib.contextmanager
def signals_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM and SIGHUP raise ``KeyboardInterrupt`` as Ctrl-C does, so
    ``finally`` blocks clean up (main thread only; elsewhere a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _raise_interrupt) for s in (signal.SIGTERM, signal.SIGHUP)}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def _debug_on(ctx: click.Context) -> bool:
    return bool(ctx.meta.get("lightamp.debug")) or os.environ.get("LIGHTAMP_DEBUG") == "1"


def _debug_traceback(ctx: click.Context) -> None:
    if _debug_on(ctx):
        traceback.print_exc()


def _save_traceback() -> str:
    """Write the current exception's traceback to a new file; returns its path."""
    fd, path = tempfile.mkstemp(prefix="lightamp-error-", suffix=".log")
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(f"lightamp {' '.join(sys.argv[1:])}\n")
        traceback.print_exc(file=f)
    return path


def _setup_logging() -> None:
    """Warnings of the ``lightamp`` loggers as ``warning: ...`` lines on stderr."""
    logger = logging.getLogger("lightamp")
    if not any(getattr(h, "_lightamp", False) for h in logger.handlers):
        handler = logging.StreamHandler()
        handler.setFormatter(logging.Formatter("%(levelname)s: %(message)s"))
        handler._lightamp = True  # type: ignore[attr-defined]
        logger.addHandler(handler)
        logger.setLevel(logging.INFO)


@click.group(cls=LightampGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="lightamp")
@click.option("--debug", is_flag=True, help="On an error, also print the full traceback.")
@click.pass_context
def main(ctx: click.Context, debug: bool) -> None:
    """View-dependent light amplification for head-mounted displays (VRST 2009)."""
    ctx.meta["lightamp.debug"] = debug


def _scenario_eye(config: Any) -> tuple[float, float, float]:
    """The scenario's standing eye (world metres): where a still, scripted or OpenTrack
    head stands, so that its trace replays inside the scenario's room."""
    from .scenarios.city import Layout

    x, y, z = Layout(config.building, config.viewer).eye
    return float(x), float(y), float(z)


@main.command()
@click.option("--config", "config_path", type=click.Path(dir_okay=False, path_type=Path),
              help="Scenario TOML file over the defaults (listed in the packaged helicopter.toml).")
@click.option("--scenario", "scenario", default=None, metavar="NAME",
              help="A packaged scenario instead of --config: helicopter, flash-test.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              default=Path("out"), show_default=True, help="Output folder.")
@click.option("--trace", type=click.Path(dir_okay=False, path_type=Path),
              help="Drive the head from a recorded trace (CSV) instead of the script.")
@click.option("--stereo/--mono", default=None, help="Side-by-side stereo video, or mono.")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
              help="Override a scenario key, e.g. --set video.fps=10 (repeatable).")
@click.option("--no-progress", is_flag=True, help="No progress bar.")
@click.option("--scene", "scene_path", type=click.Path(dir_okay=False, path_type=Path),
              default=None, metavar="SCENE.glb",
              help="Your own glTF 2.0 scene (KHR_lights_punctual lights, as Blender exports "
                   "it) instead of the helicopter: SCENE-figure.png, SCENE.mp4, "
                   "SCENE-metrics.csv/png.")
@click.option("--light-scale", type=click.FloatRange(min=0, min_open=True), default=1.0,
              show_default=True, help="With --scene: multiply its light intensities.")
def demo(config_path: Path | None, scenario: str | None, out_dir: Path, trace: Path | None,
         stereo: bool | None, sets: tuple[str, ...], no_progress: bool,
         scene_path: Path | None, light_scale: float) -> None:
    """Render the helicopter scenario: figure3.png, helicopter.mp4, metrics.csv/png
    (--scenario flash-test: also the flash report with and without the governor).

    With --scene SCENE.glb: the same for your scene, its lights amplified, the head
    turning across its brightest light."""
    from .scenarios import load_config, run_demo
    from .scenarios.config import scenario_path
    from .tracking import open_source

    if scenario and config_path:
        raise click.UsageError("give --config or --scenario, not both")
    if scenario and scene_path:
        raise click.UsageError("give --scenario or --scene, not both")
    try:
        if scenario:
            config_path = scenario_path(scenario)
        config = load_config(config_path, _parse_sets(sets))
        source = open_source(f"trace:{trace}") if trace else None
        if scene_path is not None:
            from .scenarios.user_demo import run_user_demo

            paths = run_user_demo(config, scene_path, out_dir, scale=light_scale,
                                  progress=not no_progress, stereo=stereo,
                                  pose_source=source)
        else:
            paths = run_demo(config, out_dir, progress=not no_progress, stereo=stereo,
                             pose_source=source)
    except (ValueError, OSError, RuntimeError) as exc:
        raise _fail(exc) from exc
    click.echo("wrote:")
    for path in paths:
        click.echo(f"  {path}")


@main.command()
@click.option("--config", "config_path", type=click.Path(dir_okay=False, path_type=Path),
              help="Scenario TOML file.")
@click.option("--opentrack", "opentrack", is_flag=False, flag_value=DEFAULT_OPENTRACK,
              default=None, metavar="[HOST:PORT]",
              help=f"Head pose from OpenTrack's UDP output (default {DEFAULT_OPENTRACK}).")
@click.option("--source", "source_spec", metavar="SPEC",
              help="Any pose source: trace:FILE, opentrack[:HOST:PORT], still, look-around.")
@click.option("--filter/--no-filter", "use_filter", default=False,
              help="One Euro filter on the tracked head and gaze.")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
              help="Override a scenario key (repeatable).")
@click.option("--frames", "max_frames", type=click.IntRange(min=1), default=None, metavar="N",
              help="Stop after N frames (default: run until Esc or the window is closed).")
@click.option("--screenshot", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Write the last frame shown, read back from the window (with --xr: both "
                   "eyes as they went to the runtime), to this PNG.")
@click.option("--xr", "use_xr", is_flag=True,
              help="Show it in an OpenXR headset (needs lightamp[xr] and a runtime).")
@click.option("--report", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="With --xr: write the session's frames, poses, states and each eye's "
                   "image statistics (read back from the runtime's images) to this JSON.")
@click.option("--xr-graphics", type=click.Choice(["auto", "egl", "glx"]), default="auto",
              show_default=True,
              help="With --xr: OpenGL through EGL (XR_MNDX_egl_enable) or GLX; auto: EGL "
                   "where the runtime offers it.")
@click.option("--light-scale", type=click.FloatRange(min=0, min_open=True), default=1.0,
              show_default=True, help="Multiply a glTF scene's light intensities (candela, lux).")
@click.argument("scene_path", metavar="[SCENE.glb]", required=False,
                type=click.Path(dir_okay=False, path_type=Path))
def view(config_path: Path | None, opentrack: str | None, source_spec: str | None,
         use_filter: bool, sets: tuple[str, ...], max_frames: int | None,
         screenshot: Path | None, use_xr: bool, report: Path | None,
         xr_graphics: str, light_scale: float, scene_path: Path | None) -> None:
    """Interactive window: mouse-look, WASD; keys toggle amplification, stereo, HDR.

    With SCENE.glb (glTF 2.0 with KHR_lights_punctual lights, as Blender exports it) it
    shows that scene, its lights amplified, instead of the helicopter."""
    from .scenarios import load_config, run_viewer
    from .tracking import close_source, open_source

    if opentrack and source_spec:
        raise click.UsageError("give --opentrack or --source, not both")
    if use_xr:
        if opentrack or source_spec:
            raise click.UsageError("--xr takes the head from the headset: no --opentrack "
                                   "or --source with it")
        if scene_path is not None:
            raise click.UsageError("--xr shows the helicopter scenario; a SCENE file goes "
                                   "with the window viewer")
        _view_xr(config_path, sets, max_frames, use_filter, report, xr_graphics, screenshot)
        return
    if report is not None:
        raise click.UsageError("--report goes with --xr")
    spec = f"opentrack:{opentrack}" if opentrack else source_spec
    try:
        config = load_config(config_path, _parse_sets(sets))
        source = (open_source(spec, filter=use_filter, origin=_scenario_eye(config))
                  if spec else None)
        try:
            result = run_viewer(config, pose_source=source, max_frames=max_frames,
                                screenshot=screenshot, scene_path=scene_path,
                                light_scale=light_scale)
        finally:
            if source is not None:
                close_source(source)
    except (ValueError, OSError, RuntimeError) as exc:
        raise _fail(exc) from exc
    if result.screenshot is not None:
        click.echo(f"wrote: {result.screenshot}")


def _view_xr(config_path: Path | None, sets: tuple[str, ...], max_frames: int | None,
             use_filter: bool, report: Path | None, graphics: str,
             screenshot: Path | None) -> None:
    """``view --xr``: the scenario in the active OpenXR runtime."""
    from .scenarios import load_config
    from .scenarios.xr_app import run_xr_viewer

    try:
        config = load_config(config_path, _parse_sets(sets))
        result = run_xr_viewer(config, max_frames=max_frames, use_filter=use_filter,
                               graphics=graphics, measure=report is not None,
                               screenshot=screenshot)
        if report is not None:
            result.save(report)
    except (ValueError, OSError, RuntimeError) as exc:
        raise _fail(exc) from exc
    end = "ended cleanly" if result.ended_cleanly else f"ended in {result.states[-1:]}"
    gov = result.info.get("flash_governor")
    flash = ("flash governor off" if gov is None else
             f"flash governor limited {gov['limited_frames']} frames")
    click.echo(f"xr: {result.frames} frames, {result.submitted} submitted to "
               f"{result.info.get('system')}; session {end}; {flash}")
    for path in (report, result.screenshot):
        if path is not None:
            click.echo(f"wrote: {path}")


@main.command()
@click.argument("out", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--source", "source_spec", default=f"opentrack:{DEFAULT_OPENTRACK}",
              show_default=True, metavar="SPEC",
              help="What to record: opentrack[:HOST:PORT], trace:FILE, look-around, still, "
                   "xr (an OpenXR headset: head and eye gaze).")
@click.option("--duration", type=FiniteFloat(0.0, 86_400.0), default=10.0,
              show_default=True, help="Seconds to record (at most a day).")
@click.option("--rate", type=FiniteFloat(0.0, 1000.0), default=60.0,
              show_default=True, help="Samples per second (at most 1000).")
@click.option("--filter/--no-filter", "use_filter", default=False,
              help="Record the One Euro filtered pose.")
@click.option("--config", "config_path", type=click.Path(dir_okay=False, path_type=Path),
              help="Scenario TOML whose eye is the head's place for still, look-around and "
                   "OpenTrack's zero (default: the packaged scenario's).")
def record(out: Path, source_spec: str, duration: float, rate: float, use_filter: bool,
           config_path: Path | None) -> None:
    """Record a head-pose session to a trace CSV (replay it with demo --trace).

    Every source is sampled in real time (a scripted one too), so memory grows at the
    rate's pace and Ctrl-C saves what was recorded at once."""
    from tqdm import tqdm

    from .scenarios import load_config
    from .tracking import close_source, open_source, record_session
    from .tracking.factory import record_frames

    frames = record_frames(duration, rate)          # ValueError beyond MAX_RECORD_FRAMES
    if source_spec.strip() == "xr":
        _record_xr(out, duration, use_filter)
        return
    try:
        eye = _scenario_eye(load_config(config_path))
        source = open_source(source_spec, filter=use_filter, origin=eye)
    except (ValueError, OSError) as exc:
        raise _fail(exc) from exc
    try:
        with tqdm(total=frames, unit="pose", desc="recording") as bar:
            rows = record_session(source, out, duration_s=duration, rate_hz=rate,
                                  realtime=True, on_frame=lambda t, k: bar.update(1))
    except (ValueError, OSError) as exc:
        raise _fail(exc) from exc
    finally:
        close_source(source)
    stats = getattr(source, "stats", None)
    if stats is not None and hasattr(stats, "summary"):
        click.echo(stats.summary())
    click.echo(f"wrote {rows} poses to {out}")


def _record_xr(out: Path, duration: float, use_filter: bool) -> None:
    """``record --source xr``: the headset's head and gaze at its own frame rate."""
    from tqdm import tqdm

    from .scenarios import load_config
    from .scenarios.xr_app import record_xr

    try:
        with tqdm(total=round(duration, 1), unit="s", desc="recording") as bar:
            def progress(t: float, k: int) -> None:
                bar.n = min(round(t, 1), bar.total)
                bar.refresh()

            rows = record_xr(out, load_config(None, {}), duration_s=duration,
                             use_filter=use_filter, on_frame=progress)
    except (ValueError, OSError, RuntimeError) as exc:
        raise _fail(exc) from exc
    click.echo(f"wrote {rows} poses to {out}")


@main.command("render-scene", context_settings={"ignore_unknown_options": True},
              add_help_option=False)
@click.argument("args", nargs=-1, type=click.UNPROCESSED)
def render_scene(args: tuple[str, ...]) -> None:
    """Render the lit test scene with a visible beam to a PNG (--help for options)."""
    from .scenarios.demo_scene import main as demo_scene

    argv = list(args) or ["out/scene.png"]
    if argv[0].startswith("-") and argv[0] not in ("-h", "--help"):
        argv.insert(0, "out/scene.png")
    try:
        demo_scene(argv)
    except (ValueError, OSError, RuntimeError) as exc:
        raise _fail(exc) from exc


@main.command()
def profiles() -> None:
    """List the HMD profiles: per-eye resolution and field of view."""
    from .core import PROFILES

    click.echo(f"{'name':10} {'per eye':>11} {'h FOV':>7} {'v FOV':>7} {'diag':>7}  notes")
    for p in PROFILES.values():
        click.echo(f"{p.name:10} {p.width:>5}×{p.height:<5} {p.h_fov_deg:6.1f}° "
                   f"{p.v_fov_deg:6.1f}° {p.diag_fov_deg:6.1f}°  {p.notes}")


@main.command("check-flashes")
@click.argument("video", type=click.Path(path_type=Path))
@click.option("--fps", type=float, default=None,
              help="Frame rate: needed for a folder of PNG frames; overrides a video's own.")
@click.option("--fov-deg", "fov_deg", type=float, nargs=2, default=None, metavar="H V",
              help="HMD convention: the view's horizontal and vertical field of view, degrees.")
@click.option("--hmd", default=None, metavar="NAME",
              help="HMD convention from a profile's field of view (see `lightamp profiles`).")
@click.option("--csv", "csv_path", type=click.Path(dir_okay=False, path_type=Path),
              help="Write a row per frame to this CSV.")
@click.option("--json", "json_path", type=click.Path(dir_okay=False, path_type=Path),
              help="Write the summary to this JSON file.")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False, path_type=Path),
              help="Write a plot of flashes per second to this PNG.")
@click.option("--full-resolution", is_flag=True,
              help="Sample every pixel (default: a grid of 32+ samples across a 10° field).")
def check_flashes(video: Path, fps: float | None, fov_deg: tuple[float, float] | None,
                  hmd: str | None, csv_path: Path | None, json_path: Path | None,
                  plot_path: Path | None, full_resolution: bool) -> None:
    """Check a video (or a folder of PNG frames) for flashes (WCAG 2.x SC 2.3.1).

    Exit status 0: pass; 1: fail (more than 3 general or 3 red flashes in some second);
    2: bad input. Without --fov-deg or --hmd the flat-screen convention is used.
    """
    from tqdm import tqdm

    from .safety.report import (
        failing_lines,
        plot_flashes,
        summary_line,
        write_csv,
        write_json,
    )
    from .safety.video import analyse_video

    bar = tqdm(unit="frame", desc="checking flashes", disable=None, leave=False)

    def opened(source) -> None:  # noqa: ANN001
        bar.reset(total=source.count)

    try:
        report = analyse_video(video, fps=fps, fov_deg=fov_deg, hmd=hmd,
                               stride=1 if full_resolution else None,
                               on_open=opened, on_frame=lambda _: bar.update(1))
        bar.close()
        for line in failing_lines(report):
            click.echo(line)
        click.echo(summary_line(report, str(video)))
        if csv_path:
            write_csv(report, csv_path)
        if json_path:
            write_json(report, json_path, video=str(video))
        if plot_path:
            plot_flashes({video.name: report}, plot_path)
    except (ValueError, OSError) as exc:
        bar.close()
        click.echo(f"Error: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}",
                   err=True)
        raise SystemExit(2) from None
    raise SystemExit(0 if report.verdict == "pass" else 1)


if __name__ == "__main__":
    main()
