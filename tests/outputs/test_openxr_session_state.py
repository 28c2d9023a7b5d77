"""The OpenXR session lifecycle as a table: each state entered, the action, the flags."""

import pytest
import xr

from lightamp.outputs.openxr.session_state import (
    EXPECTED,
    Action,
    SessionState,
    SessionStateMachine,
)

S = SessionState


def test_values_are_openxrs():
    for state in S:
        assert xr.SessionState(state.value).name == state.name


#: (states entered from a new machine, action on the last, running, render, quit, clean)
LIFECYCLE = [
    ([S.IDLE], Action.NONE, False, False, False, False),
    ([S.IDLE, S.READY], Action.BEGIN, True, False, False, False),
    ([S.IDLE, S.READY, S.SYNCHRONIZED], Action.NONE, True, False, False, False),
    ([S.IDLE, S.READY, S.SYNCHRONIZED, S.VISIBLE], Action.NONE, True, True, False, False),
    ([S.IDLE, S.READY, S.SYNCHRONIZED, S.VISIBLE, S.FOCUSED],
     Action.NONE, True, True, False, False),
    # focus lost (the runtime's menu), then back
    ([S.IDLE, S.READY, S.SYNCHRONIZED, S.VISIBLE, S.FOCUSED, S.VISIBLE],
     Action.NONE, True, True, False, False),
    # the app asked to exit (or the runtime stops it): stopping → end, idle, exiting → quit
    ([S.IDLE, S.READY, S.SYNCHRONIZED, S.STOPPING], Action.END, False, False, False, False),
    ([S.IDLE, S.READY, S.SYNCHRONIZED, S.STOPPING, S.IDLE],
     Action.NONE, False, False, False, False),
    ([S.IDLE, S.READY, S.SYNCHRONIZED, S.STOPPING, S.IDLE, S.EXITING],
     Action.EXIT, False, False, True, True),
    # the runtime asks to quit without the session ever running
    ([S.IDLE, S.EXITING], Action.EXIT, False, False, True, True),
    # the headset goes away mid-session
    ([S.IDLE, S.READY, S.SYNCHRONIZED, S.VISIBLE, S.FOCUSED, S.LOSS_PENDING],
     Action.LOST, False, False, True, False),
    ([S.IDLE, S.LOSS_PENDING], Action.LOST, False, False, True, False),
    # a second READY (never begin twice) and a STOPPING of a session never begun
    ([S.IDLE, S.READY, S.READY], Action.NONE, True, False, False, False),
    ([S.IDLE, S.STOPPING], Action.NONE, False, False, False, False),
]


@pytest.mark.parametrize("states, action, running, render, quit_, clean", LIFECYCLE)
def test_lifecycle_table(states, action, running, render, quit_, clean):
    m = SessionStateMachine()
    for s in states[:-1]:
        m.enter(s)
    assert m.enter(states[-1]) is action
    assert (m.running, m.should_render, m.quit, m.ended_cleanly) == (running, render, quit_,
                                                                      clean)
    assert m.state is states[-1] and m.history == states


def test_focus_only_when_focused():
    m = SessionStateMachine()
    for s in (S.IDLE, S.READY, S.SYNCHRONIZED, S.VISIBLE):
        m.enter(s)
    assert not m.focused
    m.enter(S.FOCUSED)
    assert m.focused


def test_unexpected_transitions_are_followed_and_recorded():
    m = SessionStateMachine()
    m.enter(S.IDLE)
    assert m.enter(S.FOCUSED) is Action.NONE      # skipped READY…VISIBLE
    assert m.unexpected == [(S.IDLE, S.FOCUSED)]
    assert m.state is S.FOCUSED
    ok = SessionStateMachine()
    for s in (S.IDLE, S.READY, S.SYNCHRONIZED, S.VISIBLE, S.FOCUSED, S.VISIBLE,
              S.SYNCHRONIZED, S.STOPPING, S.IDLE, S.EXITING):
        ok.enter(s)
    assert ok.unexpected == []
    assert all((a, S.LOSS_PENDING) in EXPECTED for a in S if a is not S.LOSS_PENDING)


def test_instance_loss_quits_and_is_not_clean():
    m = SessionStateMachine()
    for s in (S.IDLE, S.READY, S.SYNCHRONIZED, S.VISIBLE):
        m.enter(s)
    assert m.instance_lost() is Action.LOST
    assert (m.running, m.quit, m.lost, m.should_render) == (False, True, True, False)
    m.enter(S.EXITING)
    assert not m.ended_cleanly


def test_unknown_state_is_an_error():
    with pytest.raises(ValueError, match="UNKNOWN"):
        SessionStateMachine().enter(0)
    with pytest.raises(ValueError):
        SessionStateMachine().enter(42)
