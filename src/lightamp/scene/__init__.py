"""The scene graph and the frame loop (numpy, trimesh; no OpenGL).

Nodes carry local transforms, meshes with fixed-function materials, core lights, and the
viewer (a :class:`ViewerNode` puts the head tracker's space in the graph); the
:class:`FrameLoop` runs the frame loop's order (pose → transforms → amplifier → render).
"""

from .frame import FrameLoop, FrameState, PoseSource
from .geometry import Mesh, box, cone, cylinder, from_trimesh, load_mesh, merge, plane, sphere
from .material import Material
from .nodes import LightNode, MeshNode, Node, Scene, ViewerNode

__all__ = [
    "FrameLoop", "FrameState", "LightNode", "Material", "Mesh", "MeshNode", "Node",
    "PoseSource", "Scene", "ViewerNode", "box", "cone", "cylinder", "from_trimesh",
    "load_mesh", "merge", "plane", "sphere",
]
