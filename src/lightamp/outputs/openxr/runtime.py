"""An OpenXR session through pyopenxr: instance, system, OpenGL session, frames.

:class:`XrSession` opens everything (one-line :class:`XrError` when pyopenxr, a runtime or
a headset is missing), follows the session lifecycle (:mod:`.session_state`) and runs
frames::

    with XrSession(anchor=...) as xrs:
        for frame in xrs.frames(max_frames=100):     # xrWaitFrame, xrBeginFrame, locate
            ...frame.head (Pose, world), frame.views (one View per eye)...
            for eye in range(len(frame.views)):
                target = frame.eye_target(eye)       # acquire the eye's swapchain image
                ...draw into target.framebuffer...
        # the generator ends each frame (xrEndFrame with a projection layer, and depth
        # where XR_KHR_composition_layer_depth is offered)

Per frame, at the predicted display time: the head is the ``VIEW`` space located in the
``LOCAL`` space (the eyes' midpoint if that fails), eye gaze comes from
``XR_EXT_eye_gaze_interaction`` when the system supports it (located in the ``VIEW``
space, so in head coordinates), and each eye's pose and ``XrFovf`` from
``xrLocateViews``. All are placed in the scene by the :class:`~.views.Anchor`.

OpenGL: ``XR_MNDX_egl_enable`` (an EGL context, no window or display needed) where the
runtime offers it, else ``XR_KHR_opengl_enable`` on GLX (a hidden glfw window, needs a
display). The renderer's moderngl context is made on the same GL context.
"""

from __future__ import annotations

import ctypes
import logging
import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from lightamp.core.pose import Pose

from .formats import choose_color_format, choose_depth_format, format_name
from .session_state import Action, SessionState, SessionStateMachine
from .views import (
    Anchor,
    View,
    eye_views,
    fov_from_xr,
    gaze_in_head,
    head_from_eyes,
    head_pose,
    pose_from_posef,
)

log = logging.getLogger("lightamp.outputs.openxr")

Graphics = Literal["auto", "egl", "glx"]

INSTALL_PYOPENXR = "OpenXR support needs pyopenxr: pip install 'lightamp[xr]'"
NO_RUNTIME = ("no OpenXR runtime is installed or active ({detail}): install one and make it "
              "the active runtime (Linux: Monado or WiVRn, or SteamVR; Windows: the "
              "headset's own app or SteamVR), or point XR_RUNTIME_JSON at its manifest")
NO_HEADSET = ("the OpenXR runtime {runtime} found no headset ({detail}): connect and power "
              "on the headset, start the runtime's service (monado-service, the WiVRn "
              "server, SteamVR) and try again")

EXT_EGL = "XR_MNDX_egl_enable"
EXT_OPENGL = "XR_KHR_opengl_enable"
EXT_DEPTH = "XR_KHR_composition_layer_depth"
EXT_EYE_GAZE = "XR_EXT_eye_gaze_interaction"


class XrError(RuntimeError):
    """OpenXR is missing or failed; the message is one line saying which and what to do."""


def _xr() -> Any:
    # The OpenXR loader prints its own multi-line errors; ours say it in one line
    # (XR_LOADER_DEBUG=error shows the loader's again).
    os.environ.setdefault("XR_LOADER_DEBUG", "none")
    try:
        import xr
    except ImportError as exc:
        raise XrError(INSTALL_PYOPENXR) from exc
    return xr


def _text(v: Any) -> str:
    return v.decode() if isinstance(v, bytes) else str(v)


def runtime_extensions() -> list[str]:
    """The instance extensions the active runtime offers (``XrError`` when there is no
    runtime)."""
    xr = _xr()
    try:
        return [_text(e.extension_name) for e in xr.enumerate_instance_extension_properties()]
    except xr.ErrorResult as exc:
        raise XrError(NO_RUNTIME.format(detail=_runtime_detail(exc))) from exc


def _runtime_detail(exc: Exception) -> str:
    where = os.environ.get("XR_RUNTIME_JSON")
    name = type(exc).__name__
    if where and not os.path.isfile(where):
        return f"{name}; XR_RUNTIME_JSON names {where}, which does not exist"
    return f"{name}, XR_RUNTIME_JSON={where}" if where else name


def _failed(exc: Exception, doing: str) -> XrError:
    """One line for an OpenXR call that failed."""
    xr = _xr()
    if isinstance(exc, xr.SessionLostError | xr.InstanceLostError):
        return XrError(f"OpenXR: the session was lost while {doing} ({type(exc).__name__}): "
                       f"was the headset disconnected or the runtime stopped?")
    return XrError(f"OpenXR: the runtime refused a call while {doing} "
                   f"({type(exc).__name__}: {' '.join(str(exc).split()) or 'no detail'})")


@dataclass
class EyeTarget:
    """One eye's acquired swapchain image: draw into ``framebuffer`` (and ``depth``; set
    ``depth_written`` when you did: depth is submitted only for frames whose every eye
    wrote it)."""

    eye: int
    view: View
    framebuffer: Any
    depth: Any | None
    size: tuple[int, int]
    decode_srgb: bool
    depth_written: bool = False


@dataclass
class XrFrame:
    """One frame of the session.

    Attributes
    ----------
    index
        frame number from 0 (frames the runtime had us wait for).
    t
        predicted display time, seconds since the first frame's.
    dt
        seconds since the previous frame's predicted display time.
    display_time
        the runtime's ``XrTime`` (nanoseconds).
    should_render
        the runtime will show this frame's layers.
    head
        the head pose (world, gaze in head coordinates) at ``t``, or ``None`` when the
        runtime could not locate it (the frame loop keeps the last pose).
    views
        one :class:`View` per eye (world), or ``[]`` when they could not be located.
    """

    index: int
    t: float
    dt: float
    display_time: int
    should_render: bool
    head: Pose | None
    views: list[View]
    _session: XrSession = field(repr=False)
    _xr_views: Any = field(repr=False, default=None)
    _acquired: dict[int, dict[str, int]] = field(repr=False, default_factory=dict)
    _targets: dict[int, EyeTarget] = field(repr=False, default_factory=dict)

    def eye_target(self, eye: int) -> EyeTarget:
        """Acquire and wait for ``eye``'s swapchain image; it is released and submitted
        when the frame ends."""
        return self._session._acquire(self, eye)


class XrSession:
    """An OpenXR session (see the module docstring).

    Parameters
    ----------
    anchor
        where the runtime's ``LOCAL`` space sits in the scene.
    near, far
        clip planes of the eyes' views, metres (also the depth layer's).
    graphics
        ``"egl"`` (``XR_MNDX_egl_enable``), ``"glx"`` (``XR_KHR_opengl_enable`` on
        a hidden glfw window), or ``"auto"``: EGL where offered, else GLX.
    eye_gaze
        use ``XR_EXT_eye_gaze_interaction`` when the system supports it.
    depth
        submit depth (``XR_KHR_composition_layer_depth``) when offered.
    render
        make swapchains (``False``: a pose-only session that submits empty frames,
        e.g. for recording a trace).

    Attributes
    ----------
    ctx
        the moderngl context on the session's GL context (render with it).
    state
        the :class:`SessionStateMachine`.
    runtime_name, system_name
        as the runtime reports them.
    color_format, encoding
        the colour swapchain format and how values go in it.
    depth_format
        the depth swapchain format, or ``None`` without depth.
    gaze_supported
        whether eye gaze is tracked.
    frames_submitted
        frames ended with a projection layer; ``frames_ended`` all ended;
        ``frames_with_depth`` those submitted with depth.
    """

    def __init__(self, *, anchor: Anchor | None = None, near: float = 0.05,
                 far: float = 500.0, graphics: Graphics = "auto", eye_gaze: bool = True,
                 depth: bool = True, render: bool = True,
                 app_name: str = "lightamp") -> None:
        if graphics not in ("auto", "egl", "glx"):
            raise ValueError(f"XrSession: graphics must be auto, egl or glx, got {graphics!r}")
        if not (0 < near < far):
            raise ValueError(f"XrSession: need 0 < near < far, got near={near}, far={far}")
        self.anchor = anchor or Anchor()
        self.near, self.far = float(near), float(far)
        self.graphics, self.want_gaze, self.want_depth = graphics, eye_gaze, depth
        self.render, self.app_name = render, app_name
        self.state = SessionStateMachine()
        self.instance = self.system = self.session = None
        self.ctx = None
        self.frames_submitted = self.frames_ended = self.frames_with_depth = 0
        self.gaze_supported = False
        self.depth_format: int | None = None
        self.color_format: int | None = None
        self.offered_formats: list[int] = []
        self.encoding = "srgb"
        self._provider = None
        self._spaces: list[Any] = []
        self._swapchains: list[dict[str, Any]] = []
        self._gaze: dict[str, Any] | None = None
        self._t0: int | None = None
        self._last_time: int | None = None
        self._exit_sent = False
        self._pending: int | None = None        # display time of a frame not yet ended
        self._begun = False
        self._closed = False

    # --- opening ----------------------------------------------------------------------
    def __enter__(self) -> XrSession:
        try:
            self.open()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def open(self) -> None:
        """Create the instance, system, GL context, session, spaces and swapchains."""
        xr = _xr()
        try:
            self._open()
        except xr.ErrorResult as exc:
            raise _failed(exc, "opening the session") from exc

    def _open(self) -> None:
        xr = _xr()
        offered = runtime_extensions()
        backend = self._backend(offered)
        wanted = [EXT_OPENGL] + ([EXT_EGL] if backend == "egl" else [])
        if self.want_depth and EXT_DEPTH in offered and self.render:
            wanted.append(EXT_DEPTH)
        if self.want_gaze and EXT_EYE_GAZE in offered:
            wanted.append(EXT_EYE_GAZE)
        try:
            self.instance = xr.create_instance(xr.InstanceCreateInfo(
                application_info=xr.ApplicationInfo(application_name=self.app_name,
                                                    engine_name="lightamp"),
                enabled_extension_names=wanted))
        except xr.RuntimeUnavailableError as exc:
            raise XrError(NO_RUNTIME.format(detail=_runtime_detail(exc))) from exc
        self.extensions = wanted
        props = xr.get_instance_properties(self.instance)
        self.runtime_name = _text(props.runtime_name)
        try:
            self.system = xr.get_system(self.instance, xr.SystemGetInfo(
                form_factor=xr.FormFactor.HEAD_MOUNTED_DISPLAY))
        except (xr.FormFactorUnavailableError, xr.FormFactorUnsupportedError) as exc:
            raise XrError(NO_HEADSET.format(runtime=self.runtime_name,
                                            detail=type(exc).__name__)) from exc
        self.system_name = _text(xr.get_system_properties(self.instance, self.system)
                                 .system_name)
        self.gaze_supported = EXT_EYE_GAZE in wanted and self._system_supports_gaze()
        self._open_graphics(backend)
        binding = self._binding(backend)
        try:
            self.session = xr.create_session(self.instance, xr.SessionCreateInfo(
                system_id=self.system, next=binding.pointer))
        except xr.ErrorResult as exc:
            raise XrError(f"OpenXR: {self.runtime_name} could not create an OpenGL session "
                          f"through {backend.upper()} ({type(exc).__name__})") from exc
        self._binding_keepalive = binding
        ident = xr.Posef()
        self.space = xr.create_reference_space(self.session, xr.ReferenceSpaceCreateInfo(
            reference_space_type=xr.ReferenceSpaceType.LOCAL, pose_in_reference_space=ident))
        self.view_space = xr.create_reference_space(self.session, xr.ReferenceSpaceCreateInfo(
            reference_space_type=xr.ReferenceSpaceType.VIEW, pose_in_reference_space=ident))
        self._spaces += [self.space, self.view_space]
        if self.gaze_supported:
            self._open_gaze()
        if self.render:
            self._open_swapchains()
        log.info("OpenXR: %s, %s, %s, colour %s (%s), depth %s, gaze %s", self.runtime_name,
                 self.system_name, backend, format_name(self.color_format or 0),
                 self.encoding, format_name(self.depth_format) if self.depth_format else "off",
                 "tracked" if self.gaze_supported else "head forward")

    def _backend(self, offered: list[str]) -> str:
        if EXT_OPENGL not in offered:
            raise XrError(f"OpenXR: the runtime has no OpenGL support ({EXT_OPENGL} is not "
                          f"offered); lightamp renders with OpenGL")
        if self.graphics == "egl" or (self.graphics == "auto" and EXT_EGL in offered):
            if EXT_EGL not in offered:
                raise XrError(f"OpenXR: the runtime does not offer {EXT_EGL}; "
                              f"use graphics='glx' (needs a display)")
            return "egl"
        if not (os.environ.get("DISPLAY")):
            raise XrError("OpenXR: this runtime needs OpenGL on GLX, and there is no display "
                          "(DISPLAY is not set)")
        return "glx"

    def _open_graphics(self, backend: str) -> None:
        import moderngl

        xr = _xr()
        fn = ctypes.cast(xr.get_instance_proc_addr(self.instance,
                                                   "xrGetOpenGLGraphicsRequirementsKHR"),
                         xr.PFN_xrGetOpenGLGraphicsRequirementsKHR)
        req = xr.GraphicsRequirementsOpenGLKHR()
        xr.check_result(xr.Result(fn(self.instance, self.system, ctypes.byref(req))))
        if backend == "egl":
            from .egl import EglContext

            self._provider = EglContext()
            self._provider.make_current()
        else:
            from .glx import GlxContext

            self._provider = GlxContext()
            self._provider.make_current()
        # moderngl on the current context (its loader finds EGL's or GLX's)
        moderngl.init_context()
        self.ctx = moderngl.get_context()
        have = self.ctx.version_code
        low = req.min_api_version_supported
        need = int(low.major) * 100 + int(low.minor) * 10
        if have < need:
            raise XrError(f"OpenXR: the runtime needs OpenGL {need / 100:.1f}, "
                          f"this context has {have / 100:.1f}")

    def _binding(self, backend: str) -> Any:
        if backend == "egl":
            from xr.utils.gl.egl_util import EGLGraphicsBinding

            return EGLGraphicsBinding(self._provider)
        from .glx import GlxBinding

        return GlxBinding()

    def _system_supports_gaze(self) -> bool:
        xr = _xr()
        gaze = xr.SystemEyeGazeInteractionPropertiesEXT()
        props = xr.SystemProperties(next=ctypes.cast(ctypes.pointer(gaze), ctypes.c_void_p))
        fn = xr.raw_functions.xrGetSystemProperties
        xr.check_result(fn(self.instance, self.system, ctypes.byref(props)))
        return bool(gaze.supports_eye_gaze_interaction)

    def _open_gaze(self) -> None:
        xr = _xr()
        action_set = xr.create_action_set(self.instance, xr.ActionSetCreateInfo(
            action_set_name="lightamp_gaze", localized_action_set_name="lightamp gaze",
            priority=0))
        action = xr.create_action(action_set, xr.ActionCreateInfo(
            action_type=xr.ActionType.POSE_INPUT, action_name="eye_gaze",
            localized_action_name="Eye gaze"))
        path = xr.string_to_path(self.instance, "/user/eyes_ext/input/gaze_ext/pose")
        binding = xr.ActionSuggestedBinding(action=action, binding=path)
        xr.suggest_interaction_profile_bindings(self.instance,
                                                xr.InteractionProfileSuggestedBinding(
            interaction_profile=xr.string_to_path(
                self.instance, "/interaction_profiles/ext/eye_gaze_interaction"),
            suggested_bindings=[binding]))
        xr.attach_session_action_sets(self.session, xr.SessionActionSetsAttachInfo(
            action_sets=[action_set]))
        space = xr.create_action_space(self.session, xr.ActionSpaceCreateInfo(
            action=action, pose_in_action_space=xr.Posef()))
        self._spaces.append(space)
        self._gaze = {"set": action_set, "action": action, "space": space}

    def _open_swapchains(self) -> None:
        xr = _xr()
        from .target import ExternalImages, Present

        formats = [int(f) for f in xr.enumerate_swapchain_formats(self.session)]
        self.offered_formats = formats
        self.color_format, self.encoding = choose_color_format(formats)
        if EXT_DEPTH in self.extensions:
            self.depth_format = choose_depth_format(formats)
        configs = xr.enumerate_view_configuration_views(
            self.instance, self.system, xr.ViewConfigurationType.PRIMARY_STEREO)
        usage_color = (xr.SwapchainUsageFlags.COLOR_ATTACHMENT_BIT
                       | xr.SwapchainUsageFlags.SAMPLED_BIT)
        for cfg in configs:
            size = (int(cfg.recommended_image_rect_width),
                    int(cfg.recommended_image_rect_height))
            chain: dict[str, Any] = {"size": size}
            for kind, fmt, usage in (
                    ("color", self.color_format, usage_color),
                    ("depth", self.depth_format,
                     xr.SwapchainUsageFlags.DEPTH_STENCIL_ATTACHMENT_BIT)):
                if fmt is None:
                    continue
                handle = xr.create_swapchain(self.session, xr.SwapchainCreateInfo(
                    usage_flags=usage, format=fmt, sample_count=1, width=size[0],
                    height=size[1], face_count=1, array_size=1, mip_count=1))
                images = xr.enumerate_swapchain_images(handle, xr.SwapchainImageOpenGLKHR)
                names = [int(img.image) for img in images]
                chain[kind] = handle
                chain[kind + "_images"] = ExternalImages(self.ctx, names, size,
                                                         depth=kind == "depth")
            self._swapchains.append(chain)
        self.present = Present(self.ctx)

    @property
    def eye_sizes(self) -> list[tuple[int, int]]:
        """Each eye's swapchain image size ``(width, height)``, pixels."""
        return [c["size"] for c in self._swapchains]

    # --- events -----------------------------------------------------------------------
    def poll_events(self) -> None:
        """Handle the runtime's events (state changes, instance loss) without waiting."""
        xr = _xr()
        while True:
            try:
                event = xr.poll_event(self.instance)
            except xr.EventUnavailable:
                return
            kind = xr.StructureType(event.type)
            if kind == xr.StructureType.EVENT_DATA_INSTANCE_LOSS_PENDING:
                log.warning("OpenXR: the runtime is going away (instance loss pending)")
                self.state.instance_lost()
            elif kind == xr.StructureType.EVENT_DATA_SESSION_STATE_CHANGED:
                changed = ctypes.cast(ctypes.byref(event),
                                      ctypes.POINTER(xr.EventDataSessionStateChanged)).contents
                self._on_state(SessionState(int(changed.state)))

    def _on_state(self, new: SessionState) -> None:
        xr = _xr()
        action = self.state.enter(new)
        log.info("OpenXR session: %s", new.name)
        if action is Action.BEGIN:
            xr.begin_session(self.session, xr.SessionBeginInfo(
                primary_view_configuration_type=xr.ViewConfigurationType.PRIMARY_STEREO))
        elif action is Action.END:
            xr.end_session(self.session)
        elif action is Action.LOST:
            log.warning("OpenXR: the session was lost (headset disconnected?)")

    def request_exit(self) -> None:
        """Ask the runtime to end the session (it goes STOPPING → IDLE → EXITING)."""
        xr = _xr()
        if self.state.running and not self._exit_sent:
            xr.request_exit_session(self.session)
            self._exit_sent = True
        self.state.exit_requested = True
        if not self.state.running:
            self.state.quit = True

    # --- frames -----------------------------------------------------------------------
    def frames(self, max_frames: int | None = None,
               idle_timeout_s: float = 30.0) -> Iterator[XrFrame]:
        """Frames until the session exits (or ``max_frames``, then a clean exit).

        The loop body draws each eye through :meth:`XrFrame.eye_target`; the frame is
        ended when the body returns. ``idle_timeout_s``: how long to wait for the
        runtime to start the session before giving up (``XrError``). An OpenXR call that
        fails raises :class:`XrError` naming it."""
        xr = _xr()
        try:
            yield from self._frames(max_frames, idle_timeout_s)
        except xr.ErrorResult as exc:
            raise _failed(exc, "running frames") from exc

    def _frames(self, max_frames: int | None, idle_timeout_s: float) -> Iterator[XrFrame]:
        import time

        xr = _xr()
        count = 0
        waited_since = time.monotonic()
        while True:
            self.poll_events()
            if self.state.quit:
                return
            if not self.state.running:
                if self.state.exit_requested:
                    # the session has ended: wait for the runtime's EXITING (or give up)
                    if time.monotonic() - waited_since > idle_timeout_s:
                        log.warning("OpenXR: no EXITING after the session ended")
                        return
                    time.sleep(0.01)
                    continue
                if time.monotonic() - waited_since > idle_timeout_s:
                    raise XrError(f"OpenXR: the session did not start within "
                                  f"{idle_timeout_s:g} s (state {self.state.state.name}); "
                                  f"is the headset in use by another app?")
                time.sleep(0.01)
                continue
            if max_frames is not None and count >= max_frames and not self._exit_sent:
                self.request_exit()    # frames go on (empty) while the runtime stops
                waited_since = time.monotonic()
            self._end_dangling()
            frame_state = xr.wait_frame(self.session)
            self._pending, self._begun = int(frame_state.predicted_display_time), False
            xr.begin_frame(self.session)
            self._begun = True
            frame = self._locate(frame_state, count)
            try:
                if not self._exit_sent:
                    yield frame
                    count += 1
            finally:
                self._end_frame(frame)

    def _locate(self, frame_state: Any, index: int) -> XrFrame:
        xr = _xr()
        when = int(frame_state.predicted_display_time)
        if self._t0 is None:
            self._t0 = when
        last = self._last_time if self._last_time is not None else when
        t, dt = (when - self._t0) * 1e-9, max(0.0, (when - last) * 1e-9)
        self._last_time = when
        view_state, located = xr.locate_views(self.session, xr.ViewLocateInfo(
            view_configuration_type=xr.ViewConfigurationType.PRIMARY_STEREO,
            display_time=when, space=self.space))
        need = xr.ViewStateFlags.ORIENTATION_VALID_BIT | xr.ViewStateFlags.POSITION_VALID_BIT
        views: list[View] = []
        eyes: list[tuple[np.ndarray, np.ndarray]] = []
        if (int(view_state.view_state_flags) & int(need)) == int(need):
            eyes = [pose_from_posef(v.pose) for v in located]
            fovs = [fov_from_xr(v.fov) for v in located]
            sizes = self.eye_sizes or [(1, 1)] * len(eyes)
            views = eye_views([(p, q, f) for (p, q), f in zip(eyes, fovs, strict=True)],
                              self.anchor, near=self.near, far=self.far, sizes=sizes)
        head = self._head(when, t, eyes)
        return XrFrame(index=index, t=t, dt=dt, display_time=when,
                       should_render=bool(frame_state.should_render) and bool(views),
                       head=head, views=views, _session=self, _xr_views=located)

    def _valid(self, location: Any) -> bool:
        xr = _xr()
        need = (xr.SpaceLocationFlags.ORIENTATION_VALID_BIT
                | xr.SpaceLocationFlags.POSITION_VALID_BIT)
        return (int(location.location_flags) & int(need)) == int(need)

    def _head(self, when: int, t: float, eyes: list) -> Pose | None:
        xr = _xr()
        loc = xr.locate_space(self.view_space, self.space, when)
        if self._valid(loc):
            p, q = pose_from_posef(loc.pose)
        elif eyes:
            p, q = head_from_eyes(eyes)
        else:
            return None
        gaze = self._gaze_direction(when)
        try:
            return head_pose(t, p, q, self.anchor, gaze)
        except ValueError as exc:          # a non-finite pose from the runtime: no head
            log.debug("OpenXR: head dropped: %s", exc)
            return None

    def _gaze_direction(self, when: int) -> np.ndarray | None:
        if self._gaze is None or not self.state.focused:
            return None
        xr = _xr()
        xr.sync_actions(self.session, xr.ActionsSyncInfo(
            active_action_sets=[xr.ActiveActionSet(action_set=self._gaze["set"],
                                                   subaction_path=xr.NULL_PATH)]))
        loc = xr.locate_space(self._gaze["space"], self.view_space, when)
        need = int(xr.SpaceLocationFlags.ORIENTATION_VALID_BIT
                   | xr.SpaceLocationFlags.ORIENTATION_TRACKED_BIT)
        if (int(loc.location_flags) & need) != need:
            return None
        return gaze_in_head(pose_from_posef(loc.pose)[1])

    def _acquire(self, frame: XrFrame, eye: int) -> EyeTarget:
        xr = _xr()
        if not frame.views:
            raise XrError("OpenXR: this frame has no located views to draw")
        chain = self._swapchains[eye]
        indices = {}
        for kind in ("color", "depth"):
            if kind in chain:
                i = xr.acquire_swapchain_image(chain[kind], xr.SwapchainImageAcquireInfo())
                xr.wait_swapchain_image(chain[kind], xr.SwapchainImageWaitInfo(
                    timeout=xr.INFINITE_DURATION))
                indices[kind] = i
        frame._acquired[eye] = indices
        depth = chain["depth_images"].framebuffers[indices["depth"]] if "depth" in chain \
            else None
        target = EyeTarget(eye=eye, view=frame.views[eye],
                           framebuffer=chain["color_images"].framebuffers[indices["color"]],
                           depth=depth, size=chain["size"],
                           decode_srgb=self.encoding == "linear")
        frame._targets[eye] = target
        return target

    def _end_dangling(self) -> None:
        """End a frame that was waited for (or begun) but never ended, e.g. when Ctrl-C
        came between the calls: the runtime would block the next ``xrWaitFrame``."""
        if self._pending is None:
            return
        xr = _xr()
        if not self._begun:
            xr.begin_frame(self.session)
        xr.end_frame(self.session, xr.FrameEndInfo(
            display_time=self._pending,
            environment_blend_mode=xr.EnvironmentBlendMode.OPAQUE, layers=[]))
        self._pending = None
        self.frames_ended += 1

    def _end_frame(self, frame: XrFrame) -> None:
        self._pending = None                    # ended below, whatever happens
        xr = _xr()
        layers: list[Any] = []
        depth_infos: list[Any] = []
        rendered = bool(frame._acquired) and len(frame._acquired) == len(self._swapchains)
        if frame._acquired:
            self.ctx.finish()
        for eye in sorted(frame._acquired):
            chain = self._swapchains[eye]
            for kind in frame._acquired[eye]:
                xr.release_swapchain_image(chain[kind], xr.SwapchainImageReleaseInfo())
        if rendered and frame.should_render:
            proj_views = []
            with_depth = all(t.depth_written for t in frame._targets.values())
            for eye, located in enumerate(frame._xr_views):
                chain = self._swapchains[eye]
                w, h = chain["size"]
                rect = xr.Rect2Di(offset=xr.Offset2Di(0, 0), extent=xr.Extent2Di(w, h))
                nxt = None
                if "depth" in chain and with_depth:
                    info = xr.CompositionLayerDepthInfoKHR(
                        sub_image=xr.SwapchainSubImage(swapchain=chain["depth"],
                                                       image_rect=rect),
                        min_depth=0.0, max_depth=1.0, near_z=self.near, far_z=self.far)
                    depth_infos.append(info)
                    nxt = ctypes.cast(ctypes.pointer(info), ctypes.c_void_p)
                proj_views.append(xr.CompositionLayerProjectionView(
                    pose=located.pose, fov=located.fov,
                    sub_image=xr.SwapchainSubImage(swapchain=chain["color"], image_rect=rect),
                    next=nxt))
            layer = xr.CompositionLayerProjection(space=self.space, views=proj_views)
            layers.append(ctypes.byref(layer))
            self._keep = (proj_views, depth_infos, layer)
        xr.end_frame(self.session, xr.FrameEndInfo(
            display_time=frame.display_time,
            environment_blend_mode=xr.EnvironmentBlendMode.OPAQUE, layers=layers))
        self.frames_ended += 1
        if layers:
            self.frames_submitted += 1
            self.frames_with_depth += bool(depth_infos)

    # --- closing ----------------------------------------------------------------------
    def close(self) -> None:
        """Destroy swapchains, spaces, session, instance and the GL context."""
        if self._closed:
            return
        self._closed = True
        try:
            xr = _xr()
        except XrError:
            return
        for chain in self._swapchains:
            for kind in ("color", "depth"):
                if kind + "_images" in chain:
                    chain[kind + "_images"].release()
                if kind in chain:
                    xr.destroy_swapchain(chain[kind])
        self._swapchains.clear()
        if getattr(self, "present", None) is not None:
            self.present.release()
        for space in self._spaces:
            xr.destroy_space(space)
        self._spaces.clear()
        if self._gaze is not None:
            xr.destroy_action_set(self._gaze["set"])
            self._gaze = None
        if self.session is not None:
            xr.destroy_session(self.session)
            self.session = None
        if self.instance is not None:
            xr.destroy_instance(self.instance)
            self.instance = None
        if self._provider is not None:
            try:
                self._provider.destroy()
            except Exception as exc:  # noqa: BLE001 - teardown must not hide the result
                log.debug("OpenXR: GL context teardown: %s", exc)
            self._provider = None


__all__ = ["EyeTarget", "XrError", "XrFrame", "XrSession", "runtime_extensions"]
