"""The OpenXR session lifecycle as a pure transition table (no pyopenxr needed).

The runtime moves a session through ``XrSessionState`` and tells the app with
``XrEventDataSessionStateChanged``; the app must answer some states with a call
(OpenXR 1.0 §9.3, "Session Lifecycle")::

    IDLE ─▶ READY ─▶ SYNCHRONIZED ⇄ VISIBLE ⇄ FOCUSED
     ▲  (xrBeginSession)   │
     │                     ▼
     └──── (xrEndSession) STOPPING          IDLE ─▶ EXITING (xrDestroySession, quit)
    any ─▶ LOSS_PENDING (xrDestroySession; the headset is gone)

:class:`SessionStateMachine` takes each new state and returns the :class:`Action` the app
must take; it also tracks whether the session is running (frames must be waited, begun
and ended), whether layers should be drawn (``VISIBLE`` or ``FOCUSED``) and whether the
app should quit. The runtime asking the app to quit is ``EXITING`` (the user closed the
app from the runtime's shell), ``LOSS_PENDING`` (session lost), or an
``XrEventDataInstanceLossPending`` event (:meth:`SessionStateMachine.instance_lost`).
"""

from __future__ import annotations

import logging
from enum import Enum, IntEnum

log = logging.getLogger("lightamp.outputs.openxr")


class SessionState(IntEnum):
    """``XrSessionState`` (same values)."""

    UNKNOWN = 0
    IDLE = 1
    READY = 2
    SYNCHRONIZED = 3
    VISIBLE = 4
    FOCUSED = 5
    STOPPING = 6
    LOSS_PENDING = 7
    EXITING = 8


class Action(Enum):
    """What the app does on entering a state."""

    NONE = "none"            # bookkeeping only
    BEGIN = "begin"          # xrBeginSession: start the frame loop
    END = "end"              # xrEndSession: stop the frame loop
    EXIT = "exit"            # xrDestroySession and quit (the runtime asks the app to quit)
    LOST = "lost"            # xrDestroySession and quit: the session or headset was lost


S = SessionState

#: state entered → (action, running afterwards, quit afterwards). ``None`` for
#: "running" means "unchanged".
TABLE: dict[SessionState, tuple[Action, bool | None, bool]] = {
    S.IDLE: (Action.NONE, None, False),
    S.READY: (Action.BEGIN, True, False),
    S.SYNCHRONIZED: (Action.NONE, None, False),
    S.VISIBLE: (Action.NONE, None, False),
    S.FOCUSED: (Action.NONE, None, False),
    S.STOPPING: (Action.END, False, False),
    S.LOSS_PENDING: (Action.LOST, False, True),
    S.EXITING: (Action.EXIT, False, True),
}

#: The transitions the specification's lifecycle diagram allows (others are followed, and
#: logged as unexpected). ``LOSS_PENDING`` may come from any state.
EXPECTED: frozenset[tuple[SessionState, SessionState]] = frozenset({
    (S.UNKNOWN, S.IDLE), (S.IDLE, S.READY), (S.READY, S.SYNCHRONIZED),
    (S.SYNCHRONIZED, S.VISIBLE), (S.VISIBLE, S.FOCUSED), (S.FOCUSED, S.VISIBLE),
    (S.VISIBLE, S.SYNCHRONIZED), (S.SYNCHRONIZED, S.STOPPING), (S.STOPPING, S.IDLE),
    (S.IDLE, S.EXITING),
    *((s, S.LOSS_PENDING) for s in S if s is not S.LOSS_PENDING),
})


class SessionStateMachine:
    """Follows the session's state; :meth:`enter` says what to do (see the module doc).

    Attributes
    ----------
    state
        the current :class:`SessionState`.
    running
        between a successful ``xrBeginSession`` and ``xrEndSession``: frames must
        be waited, begun and ended.
    quit
        the app should leave its loop (``EXITING``, ``LOSS_PENDING``, instance lost).
    exit_requested
        the app asked to end (``xrRequestExitSession``), e.g. after
        ``--frames N``; the runtime then goes STOPPING → IDLE → EXITING.
    history
        every state entered, in order.
    unexpected
        transitions outside :data:`EXPECTED` (followed anyway).
    """

    def __init__(self) -> None:
        self.state = S.UNKNOWN
        self.running = False
        self.quit = False
        self.exit_requested = False
        self.lost = False
        self.history: list[SessionState] = []
        self.unexpected: list[tuple[SessionState, SessionState]] = []

    def enter(self, new: SessionState | int) -> Action:
        """The runtime reports state ``new``; returns the action the app must take."""
        new = SessionState(int(new))
        if new is S.UNKNOWN:
            raise ValueError("OpenXR session: the runtime reported state UNKNOWN")
        if (self.state, new) not in EXPECTED:
            self.unexpected.append((self.state, new))
            log.warning("OpenXR session: unexpected transition %s -> %s (followed)",
                        self.state.name, new.name)
        action, running, quit_ = TABLE[new]
        if action is Action.BEGIN and self.running:
            action = Action.NONE            # already begun: never begin twice
        if action is Action.END and not self.running:
            action = Action.NONE            # never begun: nothing to end
        self.state = new
        self.history.append(new)
        if running is not None:
            self.running = running
        self.quit = self.quit or quit_
        self.lost = self.lost or action is Action.LOST
        return action

    def instance_lost(self) -> Action:
        """``XrEventDataInstanceLossPending``: the runtime is going away; quit."""
        self.running = False
        self.quit = True
        self.lost = True
        return Action.LOST

    @property
    def should_render(self) -> bool:
        """Whether submitted layers will be shown: ``VISIBLE`` or ``FOCUSED``."""
        return self.running and self.state in (S.VISIBLE, S.FOCUSED)

    @property
    def focused(self) -> bool:
        """Whether the app has input focus (actions, such as eye gaze, can be synced)."""
        return self.state is S.FOCUSED

    @property
    def ended_cleanly(self) -> bool:
        """The session went through ``EXITING`` without being lost."""
        return self.state is S.EXITING and not self.lost


__all__ = ["EXPECTED", "TABLE", "Action", "SessionState", "SessionStateMachine"]
