"""Each layer imports only the layers below it (README, Architecture)."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "lightamp"

#: Allowed lightamp subpackages per layer, and the third-party packages it may use.
ALLOWED = {
    "core": ({"core"}, {"numpy", "numba"}),
    "scene": ({"core", "scene"}, {"numpy", "trimesh", "pygltflib"}),
    "render": ({"core", "scene", "render"}, {"numpy", "moderngl", "PIL"}),
    "tracking": ({"core", "tracking"}, {"numpy", "pandas"}),
    "tools": ({"core", "tools"}, {"numpy", "matplotlib", "PIL"}),
    "integrations": ({"core", "integrations"}, {"numpy", "numba", "panda3d", "pygfx", "pylinalg"}),
    "outputs": ({"core", "scene", "render", "tracking", "outputs"},
                {"numpy", "moderngl", "glfw", "imageio", "xr", "OpenGL"}),
    "safety": ({"core", "tools", "safety"},
               {"numpy", "matplotlib", "imageio", "imageio_ffmpeg", "PIL"}),
    "scenarios": ({"core", "scene", "render", "tracking", "tools", "outputs", "safety",
                   "scenarios"},
                  {"numpy", "pydantic", "annotated_types", "tqdm", "imageio", "glfw"}),
}


def imports_of(path: Path, layer: str, root: Path = PACKAGE) -> set[tuple[str, str]]:
    """``(kind, name)`` pairs: ("lightamp", subpackage) or ("external", top-level module).

    Relative imports are resolved against the file's own package, so ``from .. import
    scenarios`` counts as ``scenarios`` and ``from . import x`` in ``render/culling/``
    as ``render``."""
    package = path.relative_to(root).parent.parts          # e.g. ("render", "culling")
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - (node.level - 1)] if node.level > 1 \
                    else package
                target = [*base, *(node.module.split(".") if node.module else [])]
                if target:
                    found.add(("lightamp", target[0]))
                else:                    # from .. import a, b: the names are subpackages
                    found.update(("lightamp", alias.name) for alias in node.names)
                continue
            names = [node.module or ""]
        else:
            continue
        for name in names:
            top, _, rest = name.partition(".")
            if top == "lightamp":
                found.add(("lightamp", rest.partition(".")[0] or "<top>"))
            else:
                found.add(("external", top))
    return found


def test_relative_imports_resolve_to_the_subpackage_they_name(tmp_path):
    """``from .. import scenarios`` inside tracking/ is an import of scenarios (a layer
    above), not of tracking; nested packages resolve from their own folder."""
    root = tmp_path / "lightamp"
    (root / "render" / "culling").mkdir(parents=True)
    (root / "tracking").mkdir()
    cases = {
        root / "tracking" / "a.py": ("from .. import scenarios, core\nfrom . import base\n"
                                     "from ..core.pose import Pose\n",
                                     {"scenarios", "core", "tracking"}),
        root / "render" / "culling" / "b.py": ("from . import grid\nfrom .. import batch\n"
                                               "from ...scene import nodes\n",
                                               {"render", "scene"}),
    }
    for path, (text, expect) in cases.items():
        path.write_text(text)
        layer = path.relative_to(root).parts[0]
        got = {name for kind, name in imports_of(path, layer, root) if kind == "lightamp"}
        assert got == expect, (path, got)


@pytest.mark.parametrize("layer", sorted(ALLOWED))
def test_layer_imports_only_what_is_below(layer):
    stdlib = set(__import__("sys").stdlib_module_names)
    inner, outer = ALLOWED[layer]
    bad = []
    for path in sorted((PACKAGE / layer).rglob("*.py")):
        for kind, name in imports_of(path, layer):
            ok = name in inner if kind == "lightamp" else (name in outer or name in stdlib)
            if not ok:
                bad.append(f"{path.relative_to(PACKAGE)}: {kind} {name}")
    assert not bad, "layer violations:\n" + "\n".join(bad)
