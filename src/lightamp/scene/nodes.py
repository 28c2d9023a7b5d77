"""The scene graph: nodes with local transforms; mesh, light and head nodes; the scene.

A node's local matrix is ``T · R · S`` (translation, quaternion ``(x, y, z, w)``, per-axis
scale) and maps the node's frame into its parent's: ``world = parent.world · local``.
Lights and eyes look down their node's local −Z.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..core.checks import finite_vector
from ..core.head import Head
from ..core.light_table import LightTable
from ..core.lights import Light, _Clock
from ..core.pose import Pose
from ..core.transforms import compose, look_rotation, normalize, quat_from_matrix, quat_to_matrix
from .geometry import Mesh
from .material import Material

Array = NDArray[np.float64]
UpdateHook = Callable[["Node", float, float], None]


_IDENTITY = np.eye(4)
_IDENTITY.flags.writeable = False


def _frozen(a: Array) -> Array:
    """``a``, made read-only: transform fields are replaced, never changed in place, so a
    node's cached matrix cannot go stale."""
    a.flags.writeable = False
    return a


class Node:
    """A transform in the scene graph, with children and an optional update hook.

    Parameters
    ----------
    name
        used by :meth:`find` and in error messages.
    translation
        position in the parent's frame, metres.
    rotation
        unit quaternion ``(x, y, z, w)`` (normalised on assignment).
    scale
        per-axis scale, non-zero.
    on_update
        ``hook(node, t, dt)`` called by :meth:`Scene.update` before transforms
        are recomputed (``t`` seconds since the start, ``dt`` seconds since last frame).
    """

    #: Ticks on every change of any graph's structure (add, remove, a light node's light,
    #: a mesh node's mesh or material replaced), so a scene can cache its lists of nodes.
    _topology = 0
    #: Ticks on every assignment of a transform field or ``visible`` and on every tracked
    #: head pose, anywhere: a scene whose graph did not change since its last update has
    #: nothing to recompute.
    _moves = 0
    #: Ticks on every assignment of an update hook, anywhere: a scene keeps the list of
    #: its hooked nodes while neither this nor the structure changed.
    _hooks = 0

    def __init__(self, name: str = "", *, translation: ArrayLike = (0.0, 0.0, 0.0),
                 rotation: ArrayLike = (0.0, 0.0, 0.0, 1.0),
                 scale: ArrayLike = (1.0, 1.0, 1.0),
                 on_update: UpdateHook | None = None) -> None:
        self.name = str(name)
        self.translation = translation
        self.rotation = rotation
        self.scale = scale
        self.on_update = on_update
        self.visible = True
        self.world_visible = True
        self._children: list[Node] = []
        self._parent: Node | None = None
        #: Node-to-world matrix and inherited visibility, valid after ``Scene.update``.
        self.world_matrix: Array = np.eye(4)
        #: The parent's world matrix and the local matrix ``world_matrix`` was made from.
        self._world_from: tuple[Array | None, Array | None] = (None, None)

    # --- transform fields (validated) -------------------------------------------------
    @property
    def on_update(self) -> UpdateHook | None:
        """The update hook (``None``: none)."""
        return self._on_update

    @on_update.setter
    def on_update(self, hook: UpdateHook | None) -> None:
        if hook is not None and not callable(hook):
            raise ValueError(f"{self._label()}: on_update must be callable, got "
                             f"{type(hook).__name__}")
        self._on_update = hook
        Node._hooks += 1

    def _label(self) -> str:
        return f"{type(self).__name__} {self.name!r}" if self.name else type(self).__name__

    @property
    def translation(self) -> Array:
        return self._translation

    @translation.setter
    def translation(self, value: ArrayLike) -> None:
        self._translation = _frozen(finite_vector(value, 3, self._label(), "translation"))
        self._local = None
        Node._moves += 1

    @property
    def rotation(self) -> Array:
        return self._rotation

    @rotation.setter
    def rotation(self, value: ArrayLike) -> None:
        q = finite_vector(value, 4, self._label(), "rotation")
        n = float(np.linalg.norm(q))
        if n < 1e-9:
            raise ValueError(f"{self._label()}: rotation must be a non-zero quaternion")
        self._rotation = _frozen(q / n)
        self._local = None
        Node._moves += 1

    @property
    def scale(self) -> Array:
        return self._scale

    @scale.setter
    def scale(self, value: ArrayLike) -> None:
        s = finite_vector(np.broadcast_to(np.asarray(value, dtype=np.float64), (3,))
                 if np.ndim(value) == 0 else value, 3, self._label(), "scale")
        if np.any(np.abs(s) < 1e-12):
            raise ValueError(f"{self._label()}: scale must be non-zero, got {tuple(s)}")
        self._scale = _frozen(s)
        self._local = None
        Node._moves += 1

    @property
    def visible(self) -> bool:
        """Whether the node and its children are drawn (``world_visible``: and every
        parent's)."""
        return self._visible

    @visible.setter
    def visible(self, value: bool) -> None:
        self._visible = bool(value)
        Node._moves += 1

    def local_matrix(self) -> Array:
        """4×4 node-to-parent matrix ``T · R · S`` (read-only; recomputed only after the
        translation, rotation or scale is set)."""
        if self._local is None:
            self._local = _frozen(compose(self._translation, self._rotation, self._scale))
        return self._local

    def compute_world_matrix(self) -> Array:
        """Node-to-world matrix computed now from the chain of parents (no caching)."""
        m = self.local_matrix()
        p = self._parent
        while p is not None:
            m = p.local_matrix() @ m
            p = p._parent
        return m

    def world_position(self) -> Array:
        """World origin of the node as of the last :meth:`Scene.update`."""
        return self.world_matrix[:3, 3].copy()

    def world_forward(self) -> Array:
        """Unit world direction of local −Z as of the last :meth:`Scene.update`."""
        return normalize(-self.world_matrix[:3, 2])

    def look_at(self, target: ArrayLike, up: ArrayLike = (0.0, 1.0, 0.0)) -> None:
        """Rotate the node so its local −Z points at ``target`` (world coordinates).

        ``up`` (world) fixes the roll. Uses the parents' current transforms; the node's
        translation and scale are kept.
        """
        target = finite_vector(target, 3, self._label(), "look_at target")
        up = finite_vector(up, 3, self._label(), "look_at up")
        parent = np.eye(4) if self._parent is None else self._parent.compute_world_matrix()
        here = parent[:3, :3] @ self._translation + parent[:3, 3]
        if np.linalg.norm(target - here) < 1e-12:
            raise ValueError(f"{self._label()}: look_at target is the node's own position")
        world_rot = look_rotation(target - here, up)
        parent_rot = parent[:3, :3] / np.linalg.norm(parent[:3, :3], axis=0, keepdims=True)
        local = parent_rot.T @ world_rot
        self.rotation = quat_from_matrix(look_rotation(-local[:, 2], local[:, 1]))

    # --- hierarchy --------------------------------------------------------------------
    @property
    def children(self) -> tuple[Node, ...]:
        return tuple(self._children)

    @property
    def parent(self) -> Node | None:
        return self._parent

    def add(self, child: Node) -> Node:
        """Attach ``child`` (detaching it from any previous parent); returns ``child``."""
        if not isinstance(child, Node):
            raise ValueError(f"{self._label()}: can only add Nodes, got {type(child).__name__}")
        p: Node | None = self
        while p is not None:
            if p is child:
                raise ValueError(f"{self._label()}: adding {child._label()} would make a cycle")
            p = p._parent
        if child._parent is not None:
            child._parent._children.remove(child)
        child._parent = self
        self._children.append(child)
        Node._topology += 1
        return child

    def remove(self, child: Node) -> None:
        """Detach a direct child."""
        if child._parent is not self:
            raise ValueError(f"{self._label()}: {child._label()} is not a child")
        self._children.remove(child)
        child._parent = None
        Node._topology += 1

    def walk(self) -> Iterator[Node]:
        """This node and all descendants, depth first, parents before children."""
        stack: list[Node] = [self]
        while stack:
            node = stack.pop()
            yield node
            stack.extend(reversed(node._children))

    def find(self, name: str) -> Node:
        """The first node named ``name`` in :meth:`walk` order; ``KeyError`` if none."""
        for node in self.walk():
            if node.name == name:
                return node
        raise KeyError(f"no node named {name!r} under {self._label()}")

    def __repr__(self) -> str:
        return f"<{self._label()} children={len(self._children)}>"


class MeshNode(Node):
    """A node that draws a :class:`Mesh` with a :class:`Material`."""

    def __init__(self, name: str = "", mesh: Mesh | None = None,
                 material: Material | None = None, **node_kwargs: Any) -> None:
        super().__init__(name, **node_kwargs)
        self.mesh = mesh  # type: ignore[assignment]
        self.material = Material() if material is None else material

    @property
    def mesh(self) -> Mesh:
        """The mesh drawn (replaceable by another one)."""
        return self._mesh

    @mesh.setter
    def mesh(self, mesh: Mesh) -> None:
        if not isinstance(mesh, Mesh):
            raise ValueError(f"{self._label()}: mesh must be a Mesh, got {type(mesh).__name__}")
        self._mesh = mesh
        Node._topology += 1

    @property
    def material(self) -> Material:
        """The material drawn with (replaceable by another one)."""
        return self._material

    @material.setter
    def material(self, material: Material) -> None:
        if not isinstance(material, Material):
            raise ValueError(f"{self._label()}: material must be a Material, got "
                             f"{type(material).__name__}")
        self._material = material
        Node._topology += 1


class LightNode(Node):
    """A node carrying a core light: the light sits at the node's world origin and points
    along the node's world −Z.

    After each :meth:`Scene.update` the light's ``position``/``direction`` hold world
    values. :attr:`effective` is this frame's effective intensity: the base intensity
    (0 when disabled) until an amplifier sets it (see :class:`~lightamp.scene.FrameLoop`).
    In a scene it is the node's slot of the scene's light table's ``effective`` array
    (the frame loop writes that array in one step; the renderer reads it).

    If neither ``translation`` nor ``rotation`` is given, they are taken from the light's
    own position and direction, so a light written in world coordinates and added at the
    root stays where it was.
    """

    def __init__(self, light: Light, **node_kwargs: Any) -> None:
        if not isinstance(light, Light):
            raise ValueError(f"LightNode: light must be a lightamp Light, got "
                             f"{type(light).__name__}")
        light.validate()                          # before its fields place the node
        node_kwargs.setdefault("name", light.name)
        if "translation" not in node_kwargs and "rotation" not in node_kwargs:
            if hasattr(light, "position"):
                node_kwargs["translation"] = light.position
            if hasattr(light, "direction"):
                node_kwargs["rotation"] = quat_from_matrix(look_rotation(light.direction))
        super().__init__(**node_kwargs)
        self.light = light
        #: Where :attr:`effective` lives: a light table's array and this node's index
        #: there (set by the scene that lists the node), or ``None`` and :attr:`_own`.
        self._slot: tuple[LightTable, int] | None = None
        self._own = self.base if light.enabled else 0.0

    @property
    def effective(self) -> float:
        """This frame's effective intensity."""
        slot = self._slot
        return self._own if slot is None else float(slot[0].effective[slot[1]])

    @effective.setter
    def effective(self, value: float) -> None:
        slot = self._slot
        if slot is None:
            self._own = value
        else:
            slot[0].effective[slot[1]] = value

    @property
    def light(self) -> Light:
        """The core light this node carries (replaceable by another one)."""
        return self._light

    @light.setter
    def light(self, light: Light) -> None:
        if not isinstance(light, Light):
            raise ValueError(f"{self._label()}: light must be a lightamp Light, got "
                             f"{type(light).__name__}")
        light.validate()
        self._light = light
        Node._topology += 1

    @property
    def base(self) -> float:
        """The author's intensity (``light.intensity``)."""
        return float(self.light.intensity)

    @property
    def ratio(self) -> float:
        """``effective / base`` (0 when base is 0): what a visible beam's brightness follows."""
        return self.effective / self.base if self.base > 0 else 0.0

    def set_effective(self, value: float) -> None:
        """Set this frame's effective intensity (finite, ≥ 0, else ``ValueError``)."""
        x = float(value)
        if not (math.isfinite(x) and x >= 0):
            raise ValueError(f"{self._label()}: effective intensity must be finite and ≥ 0, "
                             f"got {value!r}")
        self.effective = x


class HeadNode(Node):
    """A node whose frame is the head tracker's space, so a head can ride on a moving
    parent (a vehicle, a platform). :attr:`head` is the world :class:`~lightamp.core.Head`
    the amplifier reads and views are made from.

    The tracked head pose (:attr:`tracked`, set by :meth:`track`) is relative to the node:
    its position is in the node's frame (metres) and its orientation maps head axes to the
    node's axes. After each :meth:`Scene.update` :attr:`head` is the world pose
    ``world_matrix · tracked`` (position through the full matrix; orientation the
    orthonormalised image of the head's −Z and +Y), with a tracked gaze (head coordinates)
    turned into world. Without a tracked pose the head sits at the node's origin and looks
    down the node's −Z.

    If neither ``translation`` nor ``rotation`` is given, they are taken from ``head``'s
    pose, so a head placed in world coordinates and added at the root stays where it was.
    A gaze on ``head`` is kept as a head-relative gaze.
    """

    def __init__(self, head: Head | None = None, *, name: str = "head",
                 **node_kwargs: Any) -> None:
        head = Head() if head is None else head
        if not isinstance(head, Head):
            raise ValueError(f"HeadNode {name!r}: head must be a lightamp Head, got "
                             f"{type(head).__name__}")
        if "translation" not in node_kwargs and "rotation" not in node_kwargs:
            node_kwargs["translation"] = head.position
            node_kwargs["rotation"] = head.orientation
        super().__init__(name, **node_kwargs)
        gaze = None if head.gaze is None else head.rotation.T @ head.gaze
        self.track(Pose.make(0.0, (0.0, 0.0, 0.0), gaze=gaze))
        self._head = head

    @property
    def tracked(self) -> Pose:
        """The head pose in the node's frame (the last :meth:`track`)."""
        return self._tracked

    @property
    def head(self) -> Head:
        """The world head as of the last :meth:`Scene.update` (before one: as built)."""
        return self._head

    def track(self, pose: Pose) -> None:
        """Take a tracker sample, relative to this node; applied at the next scene update.

        A non-:class:`Pose` or an unusable one (non-finite, zero quaternion or gaze) raises
        ``ValueError`` naming the node and field.
        """
        if not isinstance(pose, Pose):
            raise ValueError(f"{self._label()}: tracked pose must be a Pose, got "
                             f"{type(pose).__name__}")
        problem = pose.problem()
        if problem is not None:
            raise ValueError(f"{self._label()}: tracked pose at t={pose.t}: {problem}")
        self._tracked = pose
        self._tracked_rotation = quat_to_matrix(pose.orientation)
        self._synced = False
        Node._moves += 1

    def head_world_matrix(self) -> Array:
        """4×4 head-to-world matrix ``world_matrix · tracked`` (rotation orthonormalised),
        as of the last :meth:`Scene.update`."""
        m = self.world_matrix
        turn = m[:3, :3] @ self._tracked_rotation    # head axes in world (scale kept)
        head = np.eye(4)
        head[:3, :3] = look_rotation(-turn[:, 2], turn[:, 1])
        head[:3, 3] = m[:3, :3] @ self._tracked.position + m[:3, 3]
        return head

    def sync_head(self) -> None:
        """Compute the world :attr:`head` from the node's world matrix and the tracked pose."""
        m = self.head_world_matrix()
        g = self._tracked.gaze
        try:
            self._head = Head(m[:3, 3], quat_from_matrix(m[:3, :3]),
                              None if g is None else m[:3, :3] @ g)
        except ValueError as exc:
            raise ValueError(f"{self._label()}: world pose: {exc}") from None


class Scene:
    """A root node plus scene-wide lighting settings.

    Parameters
    ----------
    global_ambient
        ``GL_LIGHT_MODEL_AMBIENT``, linear RGB (default 0.2 as in GL).
    background
        clear colour, linear RGB.
    """

    def __init__(self, *, global_ambient: ArrayLike = (0.2, 0.2, 0.2),
                 background: ArrayLike = (0.0, 0.0, 0.0)) -> None:
        self.global_ambient = finite_vector(global_ambient, 3, "scene", "global_ambient")
        self.background = finite_vector(background, 3, "scene", "background")
        if np.any(self.global_ambient < 0) or np.any(self.background < 0):
            raise ValueError("scene: global_ambient and background must be ≥ 0")
        self.root = Node("root")
        self._table = LightTable()
        self._nodes_at = -1
        self._slotted_at = -1
        self._slotted: list[LightNode] = []      # the nodes whose slots are in the table
        self._nodes: list[LightNode] = []
        self._lights: tuple[Light, ...] = ()
        self._walked_at = -1
        self._hooked_at: tuple[int, int] | None = None   # (topology, hooks) of _hooked
        self._shown_at: tuple[Any, ...] | None = None     # (topology, _moved_at) of _shown
        self._shown = np.zeros(0, bool)
        self._hooked: list[int] = []                     # walk positions of hooked nodes
        self._walked: list[Node] = []
        self._moved_at: tuple[int, int] | None = None   # (topology, moves) last updated
        self._placed_at = -1                           # the light clock when last placed

    def add(self, node: Node) -> Node:
        """Attach ``node`` under the root; returns it."""
        return self.root.add(node)

    def find(self, name: str) -> Node:
        return self.root.find(name)

    def update(self, t: float, dt: float) -> None:
        """Run update hooks (parents first), recompute world matrices, sync lights and
        heads."""
        t, dt = float(t), float(dt)
        if not (math.isfinite(t) and math.isfinite(dt) and dt >= 0):
            raise ValueError(f"scene.update: t must be finite and dt finite ≥ 0, got {t}, {dt}")
        walk = self._walk()
        if self._hooked_at != (Node._topology, Node._hooks):
            self._hooked = [i for i, node in enumerate(walk) if node._on_update is not None]
            self._hooked_at = (Node._topology, Node._hooks)
        ticks = Node._hooks
        for i in self._hooked:
            node = walk[i]
            hook = node._on_update
            if hook is not None:
                hook(node, t, dt)
            if Node._hooks != ticks:   # a hook assigned hooks: the rest as the walk has them
                for node in walk[i + 1:]:
                    if node._on_update is not None:
                        node._on_update(node, t, dt)
                break
        self.update_transforms()

    def update_transforms(self) -> None:
        """Recompute world matrices from the local ones and sync lights and heads (no
        hooks). O(1) when no node anywhere was moved, hidden, shown, tracked, added or
        removed and no light field assigned since the last call; otherwise only the nodes
        whose local matrix or parent's world matrix changed are recomputed, and all light
        nodes' world positions and −Z axes go into the lights and the :meth:`light_table`
        in one vectorised step if a light node moved."""
        moved = (Node._topology, Node._moves)
        if moved == self._moved_at:
            if _Clock.now != self._placed_at:    # a light field assigned: placed again
                self._place_lights()
            return
        relit = self._nodes_at != Node._topology   # light nodes added or removed
        stack: list[tuple[Node, Array, bool]] = [(self.root, _IDENTITY, True)]
        while stack:
            node, parent, shown = stack.pop()
            local = node.local_matrix()
            src = node._world_from
            if src[0] is not parent or src[1] is not local:
                node.world_matrix = parent @ local
                node._world_from = (parent, local)
                relit = relit or isinstance(node, LightNode)
                if isinstance(node, HeadNode):
                    node._synced = False
            node.world_visible = shown and node._visible
            if isinstance(node, HeadNode) and not node._synced:
                node.sync_head()
            world, shown = node.world_matrix, node.world_visible
            stack.extend((c, world, shown) for c in node._children)
        self._moved_at = moved
        if relit or _Clock.now != self._placed_at:
            self._place_lights()

    def _place_lights(self) -> None:
        """Every light node's world origin and −Z axis into its light and the light table,
        in one vectorised step (after the world matrices are computed)."""
        nodes = self._light_nodes()
        if nodes:
            table = self.light_table()
            world = np.concatenate([n.world_matrix for n in nodes]).reshape(-1, 4, 4)
            try:
                table.place(world[:, :3, 3], -world[:, :3, 2])
            except ValueError as exc:             # name the node, not only its light
                node = nodes[exc.index]           # type: ignore[attr-defined]
                raise ValueError(f"{node._label()}: world transform is not finite or its "
                                 f"−Z axis is degenerate ({exc})") from None
        self._placed_at = _Clock.now

    def _walk(self) -> list[Node]:
        """Every node in :meth:`Node.walk` order (cached until the structure of a graph
        changes)."""
        if self._walked_at != Node._topology:
            self._walked = list(self.root.walk())
            self._walked_at = Node._topology
        return self._walked

    def _light_nodes(self) -> list[LightNode]:
        """The light nodes (cached until the structure of a graph changes)."""
        if self._nodes_at != Node._topology:
            self._nodes = [n for n in self._walk() if isinstance(n, LightNode)]
            self._lights = tuple(n.light for n in self._nodes)
            self._nodes_at = Node._topology
        return self._nodes

    def lights_shown(self) -> NDArray[np.bool_]:
        """Per light node (:meth:`light_nodes` order) whether it is shown
        (``world_visible``, as the last update left it); read-only, kept until the graph
        changes."""
        key = (Node._topology, self._moved_at)
        if self._shown_at != key:
            nodes = self._light_nodes()
            shown = np.fromiter((n.world_visible for n in nodes), bool, len(nodes))
            shown.flags.writeable = False
            self._shown, self._shown_at = shown, key
        return self._shown

    def light_nodes(self) -> list[LightNode]:
        """Every light node, in :meth:`Node.walk` order (the order of :meth:`lights`)."""
        return list(self._light_nodes())

    def light_table(self) -> LightTable:
        """The light nodes' lights as arrays (:class:`~lightamp.core.lights.LightTable`,
        in :meth:`light_nodes` order), brought in step now: O(1) when nothing changed;
        lights whose fields were assigned are validated and repacked; adding, removing or
        replacing light nodes rebuilds it. Positions and directions are the world values
        of the last :meth:`update` (or what was assigned to a light since)."""
        nodes = self._light_nodes()
        if self._slotted_at == self._nodes_at:
            self._table.sync(self._lights)
        else:                                     # the nodes' effective values move along
            values = [n.effective for n in nodes]
            for node in self._slotted:
                if node._slot is not None and node._slot[0] is self._table:
                    node._own, node._slot = node.effective, None
            self._table.sync(self._lights)
            self._table.effective[:] = values
            for i, node in enumerate(nodes):
                node._slot = (self._table, i)
            self._slotted, self._slotted_at = nodes, self._nodes_at
        self._lights = self._table.lights         # the same objects: later syncs skip the
        return self._table                        # per-light identity check

    def mesh_nodes(self) -> list[MeshNode]:
        """Every mesh node, in :meth:`Node.walk` order."""
        return [n for n in self._walk() if isinstance(n, MeshNode)]

    def head_nodes(self) -> list[HeadNode]:
        """Every head node, in :meth:`Node.walk` order."""
        return [n for n in self._walk() if isinstance(n, HeadNode)]

    def lights(self) -> list[Light]:
        """Every light node's light, in :meth:`light_nodes` order."""
        self._light_nodes()
        return list(self._lights)
