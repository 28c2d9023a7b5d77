"""Scenario parameters: a TOML file validated into pydantic models (extra keys forbidden).

Units at this edge are the user's: metres, seconds, degrees. :func:`load_config` takes the
defaults (the models' own, written out with comments in the packaged ``helicopter.toml``,
which a test keeps equal to them), an optional user file over them, and optional
overrides (e.g. from the command line) over both; any problem raises one
:class:`ScenarioError` naming the file, the dotted key and what is allowed.
"""

from __future__ import annotations

import copy
import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal, get_args, get_origin

import annotated_types as at
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from lightamp.core.hmd import PROFILES

#: The packaged default scenario file.
DEFAULT_FILE = "helicopter.toml"


class ScenarioError(ValueError):
    """A bad scenario: ``source`` (file or "overrides"), ``key`` (dotted path), ``allowed``."""

    def __init__(self, message: str, *, source: str = "", key: str = "",
                 allowed: str = "") -> None:
        super().__init__(message)
        self.source, self.key, self.allowed = source, key, allowed


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


class HelicopterConfig(_Section):
    """The helicopter's circular flight about the building's vertical axis."""

    path_radius: Annotated[float, Field(gt=12.0, le=200.0)] = 30.0
    """Radius of the circle, metres (outside the building)."""
    altitude: Annotated[float, Field(ge=3.0, le=100.0)] = 10.0
    """Height above the street, metres."""
    speed: Annotated[float, Field(ge=0.0, le=80.0)] = 6.0
    """Speed along the path, m/s (0 hovers)."""
    front_time: Annotated[float, Field(ge=-1000.0, le=1000.0)] = 6.0
    """Time (s) at which it is straight in front of the viewer's window."""
    clockwise: bool = False
    """Direction of flight seen from above."""
    rotor_rpm: Annotated[float, Field(ge=0.0, le=2000.0)] = 240.0
    """Main rotor speed, revolutions per minute (the tail rotor turns 5× faster)."""


class LampConfig(_Section):
    """The searchlight: ``intensity = c0 + c1·D_beam + c2·A`` (paper Figure 2)."""

    c0: Annotated[float, Field(gt=0.0, le=1000.0)] = 5.0
    """Base intensity."""
    c1: Annotated[float, Field(ge=0.0, le=1000.0)] = 5.0
    """Weight of the beam-line term D."""
    c2: Annotated[float, Field(ge=0.0, le=1000.0)] = 6.0
    """Weight of the orientation term A."""
    d_min: Annotated[float, Field(ge=0.0, le=100.0)] = 1.0
    """Distance from the beam's axis (m) within which D = 1."""
    d_max: Annotated[float, Field(gt=0.0, le=1000.0)] = 10.0
    """Distance from the beam's axis (m) beyond which D = 0."""
    cutoff: Annotated[float, Field(gt=0.0, le=90.0)] = 8.0
    """Spot half-angle, degrees."""
    exponent: Annotated[float, Field(ge=0.0, le=128.0)] = 10.0
    """GL spot exponent."""
    beam_length: Annotated[float, Field(gt=0.0, le=500.0)] = 45.0
    """Length of the visible beam cone, metres."""
    beam: bool = True
    """A visible beam (and glow), amplified by the beam-line term D_beam; ``false``: a
    plain spot, amplified by the screen-centre term D_screen (sharp about the gaze)."""
    sweep: Annotated[float, Field(ge=0.0, le=50.0)] = 8.0
    """Half-width (m) of the searchlight's sweep across the façade it faces."""
    sweep_period: Annotated[float, Field(gt=0.0, le=600.0)] = 5.0
    """Period (s) of one sweep back and forth."""


class ViewerConfig(_Section):
    """The trainee in the room: the HMD and the high-acuity area."""

    hmd: str = "v8"
    """HMD profile name (``lightamp.core.hmd.PROFILES``)."""
    fovea: Annotated[float, Field(gt=0.0, le=90.0)] = 15.0
    """Angular size (degrees, full cone) of the area around the gaze that is amplified."""
    storey: Annotated[int, Field(ge=0, le=9)] = 1
    """Storey of the room (0 = ground floor); must be below ``building.storeys``."""
    eye_height: Annotated[float, Field(ge=0.5, le=2.5)] = 1.7
    """Eye height above the room's floor, metres."""
    distance_from_window: Annotated[float, Field(ge=0.3, le=5.0)] = 2.2
    """How far inside the façade the viewer stands, metres."""

    @field_validator("hmd")
    @classmethod
    def _known_hmd(cls, v: str) -> str:
        if v.lower() not in PROFILES:
            raise ValueError("unknown HMD profile")
        return v


class BuildingConfig(_Section):
    """The building: storeys of windows around an interior room."""

    storeys: Annotated[int, Field(ge=1, le=10)] = 4
    storey_height: Annotated[float, Field(ge=2.5, le=6.0)] = 3.2
    width: Annotated[float, Field(ge=8.0, le=40.0)] = 18.0
    depth: Annotated[float, Field(ge=8.0, le=40.0)] = 12.0


class HeadMotionConfig(_Section):
    """The scripted head motion of the video."""

    kind: Literal["look_around", "fixed", "follow", "sweep"] = "look_around"
    """``look_around``: scans the room and the street, turns to the helicopter as it passes
    and is caught by the beam; ``fixed``: looks straight out of the window; ``follow``:
    keeps the head on the helicopter; ``sweep``: turns back and forth across the lamp
    (the flash test)."""
    amplitude: Annotated[float, Field(ge=0.0, le=90.0)] = 40.0
    """Largest yaw away from the window's normal while looking around (``sweep``: away
    from the lamp), degrees."""
    sweep_hz: Annotated[float, Field(gt=0.0, le=30.0)] = 5.0
    """``sweep``: back-and-forth cycles per second (the gaze crosses the lamp twice each)."""


class DisplayConfig(_Section):
    """How frames are rendered."""

    mode: Literal["ldr", "hdr"] = "ldr"
    """``ldr``: colours clamp to [0, 1] as the paper's HMD; ``hdr``: linear + tone map."""
    exposure: Annotated[float, Field(gt=0.0, le=100.0)] = 1.0
    """HDR exposure (multiplies linear colour before tone mapping)."""
    stereo: bool = False
    """Side-by-side stereo video (left | right) instead of mono."""
    width: Annotated[int, Field(ge=16, le=4096)] | None = None
    """Per-eye width in pixels; default the HMD's."""
    height: Annotated[int, Field(ge=16, le=4096)] | None = None
    """Per-eye height in pixels; default the HMD's."""


class VideoConfig(_Section):
    """Length and rate of the video and the metrics log."""

    duration: Annotated[float, Field(gt=0.0, le=600.0)] = 12.0
    """Seconds."""
    fps: Annotated[int, Field(ge=1, le=120)] = 30
    """Frames per second."""


class SafetyConfig(_Section):
    """Photosensitive safety (docs/safety.md): the live flash governor and the flash report."""

    governor: bool = True
    """The flash governor on the amplifier (``false`` turns it off)."""
    flash_limit: Annotated[int, Field(ge=1, le=10)] = 3
    """Flashes per second the governor keeps the view at or under (WCAG: 3)."""
    report: bool = False
    """The demo also renders the pass without the governor and writes the flash report
    and plot for both (the ``flash-test`` scenario sets it)."""


class ScenarioConfig(_Section):
    """The whole helicopter scenario; every section has defaults."""

    helicopter: HelicopterConfig = HelicopterConfig()
    lamp: LampConfig = LampConfig()
    viewer: ViewerConfig = ViewerConfig()
    building: BuildingConfig = BuildingConfig()
    head_motion: HeadMotionConfig = HeadMotionConfig()
    display: DisplayConfig = DisplayConfig()
    video: VideoConfig = VideoConfig()
    safety: SafetyConfig = SafetyConfig()
    source: str = Field(default="<defaults>", exclude=True)
    """Where the values came from (for messages); not a TOML key."""

    @property
    def resolution(self) -> tuple[int, int]:
        """Per-eye ``(width, height)`` in pixels: the explicit one, else the HMD's.

        With only one of width/height given, the other follows the HMD's aspect.
        """
        p = PROFILES[self.viewer.hmd.lower()]
        w, h = self.display.width, self.display.height
        if w is None and h is None:
            return p.width, p.height
        if w is None:
            w = max(16, round(h * p.aspect))
        if h is None:
            h = max(16, round(w / p.aspect))
        return int(w), int(h)

    @property
    def flash_limit(self) -> int | None:
        """The governor's flash limit, or ``None`` with the governor off."""
        return self.safety.flash_limit if self.safety.governor else None

    @property
    def frame_count(self) -> int:
        """Frames in the video: ``round(duration · fps)``, at least 1."""
        return max(1, round(self.video.duration * self.video.fps))


# --- loading ------------------------------------------------------------------------

def default_path() -> Path:
    """The packaged default scenario file."""
    return Path(str(resources.files("lightamp.scenarios").joinpath(DEFAULT_FILE)))


def scenario_names() -> list[str]:
    """The packaged scenarios (``NAME.toml`` files), e.g. ``helicopter``, ``flash-test``."""
    folder = resources.files("lightamp.scenarios")
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def scenario_path(name: str) -> Path:
    """The packaged scenario file ``name`` (see :func:`scenario_names`)."""
    if name not in scenario_names():
        raise ScenarioError(f"--scenario: unknown scenario {name!r}; known: "
                            f"{', '.join(scenario_names())}", key="scenario")
    return Path(str(resources.files("lightamp.scenarios").joinpath(f"{name}.toml")))


def load_config(path: Path | str | None = None, overrides: dict | None = None) -> ScenarioConfig:
    """Read a scenario: packaged defaults, then ``path`` over them, then ``overrides``.

    Parameters
    ----------
    path
        a TOML file; ``None`` uses the defaults only. A file may give any subset of keys.
    overrides
        nested (``{"video": {"fps": 10}}``) or dotted (``{"video.fps": 10}``)
        values applied last; ``None`` values are ignored.

    Raises
    ------
    ScenarioError
        For a missing or malformed file, an unknown key, a wrong type or an out-of-range
        value; the message names the file, the dotted key and what is allowed.
    """
    data: dict[str, Any] = {}
    source = "<defaults>"
    if path is not None:
        path = Path(path)
        source = str(path)
        data = _read_toml(path)
    if overrides:
        over = _expand_dotted(overrides, source)
        data = _deep_merge(data, over)
        source = f"{source} + overrides" if path is not None else "overrides"
    return validate_config(data, source)


def validate_config(data: dict[str, Any], source: str = "<dict>") -> ScenarioConfig:
    """Validate a nested dict of scenario values; errors as :func:`load_config`."""
    if "source" in data:
        raise ScenarioError(f"{source}: source: unknown key", source=source, key="source")
    try:
        cfg = ScenarioConfig.model_validate(data)
    except ValidationError as exc:
        raise _scenario_error(exc, source) from None
    if cfg.lamp.d_min >= cfg.lamp.d_max:
        raise ScenarioError(
            f"{source}: lamp.d_min: must be < lamp.d_max ({cfg.lamp.d_min} ≥ "
            f"{cfg.lamp.d_max}); allowed: a number in [0, 100] and < lamp.d_max",
            source=source, key="lamp.d_min", allowed="< lamp.d_max")
    if cfg.viewer.storey >= cfg.building.storeys:
        raise ScenarioError(
            f"{source}: viewer.storey: the room's storey ({cfg.viewer.storey}) is not in the "
            f"building; allowed: an integer in [0, building.storeys - 1 = "
            f"{cfg.building.storeys - 1}]",
            source=source, key="viewer.storey", allowed=f"[0, {cfg.building.storeys - 1}]")
    return cfg.model_copy(update={"source": source})


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        text = path.read_bytes()
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read scenario file: {exc.strerror or exc}",
                            source=str(path)) from None
    try:
        # utf-8-sig: editors (Notepad, Excel) may start the file with a byte-order mark
        return tomllib.loads(text.decode("utf-8-sig"))
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: not UTF-8 text: {exc}", source=str(path)) from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: malformed TOML: {exc}", source=str(path)) from None
    except RecursionError:
        raise ScenarioError(f"{path}: malformed TOML: nested too deeply (arrays or tables "
                            f"inside each other); a scenario needs two levels",
                            source=str(path)) from None


def _expand_dotted(overrides: dict, source: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in overrides.items():
        if value is None:
            continue
        if isinstance(value, dict):
            value = _expand_dotted(value, source)
        parts = str(key).split(".")
        node = out
        for p in parts[:-1]:
            nxt = node.setdefault(p, {})
            if not isinstance(nxt, dict):
                raise ScenarioError(f"overrides: {key}: {p!r} is a value, not a section",
                                    source="overrides", key=str(key))
            node = nxt
        last = parts[-1]
        if isinstance(value, dict) and isinstance(node.get(last), dict):
            node[last] = _deep_merge(node[last], value)
        else:
            node[last] = value
    return out


def _deep_merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _scenario_error(exc: ValidationError, source: str) -> ScenarioError:
    lines, first_key, first_allowed = [], "", ""
    for err in exc.errors(include_url=False):
        loc = tuple(p for p in err["loc"] if isinstance(p, str))
        key = ".".join(loc) if loc else "(top level)"
        allowed = _allowed(loc, err)
        what = err["msg"].removeprefix("Value error, ")
        if err["type"] == "extra_forbidden":
            what = "unknown key"
        elif isinstance(err.get("input"), float) and not math.isfinite(err["input"]):
            what = "must be a finite number"     # not pydantic's bound it failed to compare
        got = "" if err["type"] in ("extra_forbidden", "missing") or "input" not in err \
            else f" (got {err['input']!r})"
        line = f"{key}: {what}{got}" + (f"; allowed: {allowed}" if allowed else "")
        lines.append(line)
        if not first_key:
            first_key, first_allowed = key, allowed
    head = f"{source}: " if len(lines) == 1 else f"{source}: {len(lines)} problems: "
    return ScenarioError(head + "; ".join(lines), source=source, key=first_key,
                         allowed=first_allowed)


def _allowed(loc: tuple[str, ...], err: dict[str, Any]) -> str:
    """What a key accepts, from the model's field declarations."""
    model: type[BaseModel] = ScenarioConfig
    for i, name in enumerate(loc):
        fields = model.model_fields
        if name not in fields:
            keys = ", ".join(k for k in fields if k != "source")
            return f"keys {'in [' + '.'.join(loc[:i]) + '] ' if i else ''}are {keys}"
        info = fields[name]
        ann = info.annotation
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            model = ann
            continue
        if i != len(loc) - 1:
            return ""
        return _describe_field(name, info, err)
    if err["type"] == "value_error" and model is ViewerConfig and "HMD" in err["msg"]:
        return ", ".join(PROFILES)
    return ""


def _describe_field(name: str, info: Any, err: dict[str, Any]) -> str:
    if name == "hmd":
        return "one of " + ", ".join(PROFILES)
    ann = info.annotation
    if get_origin(ann) is Literal:
        return " | ".join(repr(a) for a in get_args(ann))
    optional = type(None) in get_args(ann)
    metadata = list(info.metadata)
    base_type = ann
    for a in get_args(ann) if optional else ():
        if a is not type(None):
            base_type = get_args(a)[0] if get_origin(a) is Annotated else a
            for m in getattr(a, "__metadata__", ()):
                metadata.extend(getattr(m, "metadata", [m]))
    lo = hi = None
    lo_open = hi_open = False
    for m in metadata:
        if isinstance(m, at.Gt):
            lo, lo_open = m.gt, True
        elif isinstance(m, at.Ge):
            lo = m.ge
        elif isinstance(m, at.Lt):
            hi, hi_open = m.lt, True
        elif isinstance(m, at.Le):
            hi = m.le
    kind = {float: "a number", int: "an integer", bool: "true or false", str: "a string"}
    text = kind.get(base_type, "")
    if lo is not None or hi is not None:
        text += f" in {'(' if lo_open else '['}{lo}, {hi}{')' if hi_open else ']'}"
    return text + (" (or leave it out)" if optional else "")
