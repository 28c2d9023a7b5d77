"""The scene graph and the frame loop (numpy, trimesh; no OpenGL).

Nodes carry local transforms, meshes with fixed-function materials, core lights, and the
head (a :class:`HeadNode` puts the head tracker's space in the graph); the
:class:`FrameLoop` runs the frame loop's order (pose → transforms → amplifier → render).
"""

from .frame import FrameLoop, FrameState, PoseSource
from .geometry import Mesh, box, cone, cylinder, from_trimesh, load_mesh, merge, plane, sphere
from .material import Material
from .nodes import HeadNode, LightNode, MeshNode, Node, Scene

__all__ = [
    "FrameLoop", "FrameState", "HeadNode", "LightNode", "Material", "Mesh", "MeshNode", "Node",
    "PoseSource", "Scene", "box", "cone", "cylinder", "from_trimesh",
    "load_mesh", "merge", "plane", "sphere",
]
