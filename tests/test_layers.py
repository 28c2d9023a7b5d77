"""Each layer imports only the layers below it (README, Architecture)."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "lightamp"

#: Allowed lightamp subpackages per layer, and the third-party packages it may use.
ALLOWED = {
    "core": ({"core"}, {"numpy"}),
    "scene": ({"core", "scene"}, {"numpy", "trimesh", "pygltflib"}),
    "render": ({"core", "scene", "render"}, {"numpy", "moderngl", "PIL"}),
    "tracking": ({"core", "tracking"}, {"numpy", "pandas"}),
    "tools": ({"core", "tools"}, {"numpy", "matplotlib", "PIL"}),
    "integrations": ({"core", "integrations"}, {"numpy", "panda3d", "pygfx", "pylinalg"}),
    "outputs": ({"core", "scene", "render", "tracking", "outputs"},
                {"numpy", "moderngl", "glfw", "imageio", "xr", "OpenGL"}),
    "safety": ({"core", "tools", "safety"}, {"numpy", "matplotlib", "imageio", "PIL"}),
    "scenarios": ({"core", "scene", "render", "tracking", "tools", "outputs", "safety",
                   "scenarios"},
                  {"numpy", "pydantic", "annotated_types", "tqdm", "imageio", "glfw"}),
}


def imports_of(path: Path, layer: str) -> set[tuple[str, str]]:
    """``(kind, name)`` pairs: ("lightamp", subpackage) or ("external", top-level module)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:               # relative: ..core → core; . → this layer
                parts = (node.module or "").split(".")
                sub = parts[0] if node.level >= 2 and parts[0] else layer
                found.add(("lightamp", sub))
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
