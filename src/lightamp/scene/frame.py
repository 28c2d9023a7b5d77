"""The frame loop (docs/method.md), outside any window class.

One :meth:`FrameLoop.step` is one frame, in this order:

1. read the pose source for time ``t``: the sample becomes the head (with a
   :class:`~lightamp.scene.HeadNode`: it goes to the node, as a pose in its frame);
2. run the scene's update hooks and recompute world transforms (lights get world values;
   a head node computes its world head, ``node world matrix · tracked pose``);
3. run the amplifier once for the head (cyclopean) pose: its output array becomes the
   light table's ``effective`` in one step, which every light node's ``effective`` reads
   (without an amplifier: the base, 0 when disabled). An
   :class:`~lightamp.core.Amplifier` reads the scene's light table
   (:meth:`~lightamp.scene.Scene.light_table`: arrays kept in step with the lights, so
   a frame packs nothing unless a light changed); any other object with
   ``update(lights, head, dt)`` gets the list of light objects;
4. call ``on_frame(state)``, where a renderer draws the views made from ``state.head``
   (both eyes from the same intensities).

The clock is the caller's: ``step(t, dt)`` takes the time, so a run from a trace with a
fixed ``dt`` is deterministic frame for frame.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..core.amplifier import Amplifier
from ..core.head import Head
from ..core.pose import Pose, PoseSource
from .nodes import HeadNode, Scene

log = logging.getLogger("lightamp.scene")


@dataclass
class FrameState:
    """What one frame computed.

    Attributes
    ----------
    index
        frame number, from 0.
    t, dt
        the frame's time and step, seconds.
    pose
        the pose applied this frame, or ``None`` if the source gave none (the head
        kept its last pose). With a head node it is relative to the node's frame.
    head
        this frame's (world) :class:`~lightamp.core.Head`.
    effective
        ``(N,)`` effective intensities, in :meth:`Scene.light_nodes` order.
    """

    index: int
    t: float
    dt: float
    pose: Pose | None
    head: Head
    effective: NDArray[np.float64]


class FrameLoop:
    """Runs frames in the frame loop's order (see the module docstring).

    Parameters
    ----------
    scene
        the scene graph.
    head
        a :class:`~lightamp.core.Head` (world), replaced by the pose source's sample
        each frame; or a :class:`~lightamp.scene.HeadNode` in the scene (a head that rides
        on the graph: the pose source gives the head pose in the node's frame); or
        ``None`` for the scene's only head node.
    amplifier
        computes effective intensities; ``None`` leaves every light at its base. The
        flash limit is a stage given here: ``amplifier=governed(amp, 3, view=profile)``
        (:func:`lightamp.safety.governor.governed`: a ``GovernedAmplifier``, an
        :class:`~lightamp.core.Amplifier` whose results are rate-limited while the last
        second holds 3 flashes), handed each displayed frame in ``on_frame``
        (``loop.amplifier.observe(image)``); the demo and viewers build it so.
    pose_source
        gives a :class:`~lightamp.core.Pose` per frame; ``None`` keeps the
        head where it is (set :attr:`head` yourself between steps; with a head node, move
        the node or call its ``track``).
    on_frame
        ``callback(state)`` called last in each frame (render the views there).

    Attributes
    ----------
    head_node
        the :class:`~lightamp.scene.HeadNode` driving the head, or ``None``.
    dropped_poses
        samples rejected because a field was non-finite (the last good
        pose is held).
    """

    def __init__(self, scene: Scene, head: Head | HeadNode | None = None,
                 amplifier: Amplifier | None = None,
                 pose_source: PoseSource | None = None, *,
                 on_frame: Callable[[FrameState], None] | None = None) -> None:
        if not isinstance(scene, Scene):
            raise ValueError(f"FrameLoop: scene must be a Scene, got {type(scene).__name__}")
        node = _head_node(scene, head)
        if amplifier is not None and not hasattr(amplifier, "update"):
            raise ValueError("FrameLoop: amplifier must have an update(lights, head, dt)")
        if pose_source is not None and not callable(getattr(pose_source, "sample", None)):
            raise ValueError("FrameLoop: pose_source must have a sample(t) method")
        if on_frame is not None and not callable(on_frame):
            raise ValueError("FrameLoop: on_frame must be callable")
        self.scene = scene
        self.head_node = node
        self._head: Head = node.head if node is not None else head  # type: ignore[assignment]
        self.amplifier = amplifier
        self.pose_source = pose_source
        self.on_frame = on_frame
        self.index = 0
        self.dropped_poses = 0
        self.last_state: FrameState | None = None

    @property
    def head(self) -> Head:
        """The head the amplifier reads (world): the last frame's, or the one set."""
        return self.head_node.head if self.head_node is not None else self._head

    @head.setter
    def head(self, head: Head) -> None:
        if self.head_node is not None:
            raise ValueError(f"FrameLoop: the head is {self.head_node._label()}'s; move the "
                             f"node or call its track()")
        if not isinstance(head, Head):
            raise ValueError(f"FrameLoop: head must be a Head, got {type(head).__name__}")
        self._head = head

    def step(self, t: float, dt: float) -> FrameState:
        """Run one frame at time ``t`` (seconds) after a step of ``dt`` seconds."""
        t, dt = float(t), float(dt)
        if not (math.isfinite(t) and math.isfinite(dt) and dt >= 0):
            raise ValueError(f"FrameLoop.step: t must be finite and dt finite ≥ 0, "
                             f"got t={t}, dt={dt}")
        # 1. this frame's pose
        pose = None
        if self.pose_source is not None:
            pose = self.pose_source.sample(t)
            problem = None
            if pose is not None:
                problem = (pose.problem() if isinstance(pose, Pose)
                           else f"not a Pose: {type(pose).__name__}")
            if problem is not None:
                self.dropped_poses += 1
                level = logging.WARNING if self.dropped_poses == 1 else logging.DEBUG
                log.log(level, "FrameLoop: frame %d: dropped a pose from %s: %s (the last "
                        "good pose is held; drops are counted in dropped_poses)",
                        self.index, type(self.pose_source).__name__, problem)
                pose = None
            if pose is not None:
                if self.head_node is not None:
                    self.head_node.track(pose)     # the world head is computed in step 2
                else:
                    self._head = Head.from_pose(pose)
        # 2. animations and transforms (a head node computes its world head)
        if self.head_node is not None and not _in_scene(self.scene, self.head_node):
            raise ValueError(f"FrameLoop: {self.head_node._label()} is no longer in the "
                             f"scene")
        self.scene.update(t, dt)
        # 3. light updates, once for the head pose
        eff = self.update_lights(dt)
        state = FrameState(self.index, t, dt, pose, self.head, eff)
        self.index += 1
        self.last_state = state
        # 4. render
        if self.on_frame is not None:
            self.on_frame(state)
        return state

    def update_lights(self, dt: float = 1 / 60) -> NDArray[np.float64]:
        """Step 3 alone: set every light node's ``effective`` for the head's current pose
        and the lights' current world transforms; returns them (``(N,)``, in
        :meth:`~lightamp.scene.Scene.light_nodes` order). ``dt`` (seconds) is for
        adaptation and custom update functions."""
        table = self.scene.light_table()
        amp = self.amplifier
        checked = type(amp) is Amplifier         # its output is finite and ≥ 0, or it raises
        if isinstance(amp, Amplifier):
            eff = amp.update(table.amplifier_lights(amp.gain_d, amp.gain_a), self.head, dt)
        elif amp is not None:
            eff = np.asarray(amp.update(list(table.lights), self.head, dt), dtype=np.float64)
            if eff.shape != (len(table.lights),):
                raise ValueError(f"FrameLoop: amplifier returned shape {eff.shape} for "
                                 f"{len(table.lights)} lights")
        else:
            eff = np.where(table.enabled, table.intensity, 0.0)
        try:
            table.set_effective(eff, checked=checked)   # one step: no NaN reaches a light
        except ValueError as exc:         # name the node, not only its light
            node = self.scene.light_nodes()[exc.index]   # type: ignore[attr-defined]
            raise ValueError(f"{node._label()}: effective intensity must be finite and ≥ 0, "
                             f"got {eff[exc.index]!r}") from None  # type: ignore[attr-defined]
        return eff

    def run(self, frames: int, dt: float, *, t0: float = 0.0) -> Iterator[FrameState]:
        """Step ``frames`` times with a fixed ``dt`` starting at ``t0``; yields each state."""
        if int(frames) != frames or frames < 0:
            raise ValueError(f"FrameLoop.run: frames must be an integer ≥ 0, got {frames!r}")
        for k in range(int(frames)):
            yield self.step(t0 + k * dt, dt)


def _in_scene(scene: Scene, node: HeadNode) -> bool:
    p = node
    while p.parent is not None:
        p = p.parent
    return p is scene.root


def _head_node(scene: Scene, head: Head | HeadNode | None) -> HeadNode | None:
    """The head node that drives the head in ``scene``, or ``None`` for a bare head."""
    if isinstance(head, HeadNode):
        if not _in_scene(scene, head):
            raise ValueError(f"FrameLoop: {head._label()} is not in the scene "
                             f"(add it, or a parent, to the scene first)")
        return head
    if head is None:
        nodes = scene.head_nodes()
        if len(nodes) != 1:
            raise ValueError(f"FrameLoop: head is None, so the scene must hold exactly one "
                             f"HeadNode; it holds {len(nodes)}")
        return nodes[0]
    if not isinstance(head, Head):
        raise ValueError(f"FrameLoop: head must be a Head or a HeadNode, got "
                         f"{type(head).__name__}")
    return None
