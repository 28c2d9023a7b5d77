"""OpenGL contexts and shader sources."""

from __future__ import annotations

import re
from importlib import resources

import moderngl

GLSL_VERSION = "#version 330 core"

INSTALL_HINT = (
    "Install Mesa's EGL and OpenGL drivers (Debian/Ubuntu: "
    "`sudo apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri`), or pass the context of a "
    "window as Renderer(ctx=...)."
)


class RenderError(RuntimeError):
    """OpenGL is missing or failed (no EGL, no GL 3.3, a shader that does not compile)."""


def create_headless_context(*, libegl: str | None = None,
                            libgl: str | None = None) -> moderngl.Context:
    """A standalone OpenGL ≥ 3.3 core context through EGL (no window, no display).

    ``libegl``/``libgl`` name the shared libraries to load (default: the system's).
    """
    extra = {k: v for k, v in (("libegl", libegl), ("libgl", libgl)) if v is not None}
    try:
        return moderngl.create_context(standalone=True, backend="egl", require=330, **extra)
    except Exception as exc:  # moderngl/glcontext raise plain Exceptions
        raise RenderError(f"cannot create a headless OpenGL 3.3 context through EGL "
                          f"({exc}). {INSTALL_HINT}") from exc


def shader_source(name: str, defines: dict[str, object] | None = None,
                  includes: dict[str, str] | None = None) -> str:
    """The text of ``shaders/<name>``; files without a ``#version`` line get one, then
    ``#define`` lines for ``defines``; each line ``#include "key"`` is replaced by
    ``includes[key]`` (generated code, e.g. the light record's struct)."""
    text = resources.files("lightamp.render").joinpath("shaders", name).read_text("utf-8")

    def include(m: re.Match[str]) -> str:
        key = m.group(1)
        if includes is None or key not in includes:
            raise RenderError(f"shader {name}: nothing to include as {key!r}")
        return includes[key]

    text = re.sub(r'^#include "([^"]+)"[ \t]*\n', include, text, flags=re.MULTILINE)
    head: list[str] = []
    m = re.match(r"\s*(#version[^\n]*)\n", text)
    if m:
        head.append(m.group(1))
        text = text[m.end():]
    else:
        head.append(GLSL_VERSION)
    head += [f"#define {k} {v}" for k, v in (defines or {}).items()]
    return "\n".join(head) + "\n" + text


def build_program(ctx: moderngl.Context, vertex: str, fragment: str,
                  defines: dict[str, object] | None = None,
                  includes: dict[str, str] | None = None) -> moderngl.Program:
    """Compile and link a program from two shader files (``RenderError`` on failure);
    ``defines`` and ``includes`` as for :func:`shader_source`."""
    vertex_source = shader_source(vertex, defines, includes)
    fragment_source = shader_source(fragment, defines, includes)
    try:
        return ctx.program(vertex_shader=vertex_source, fragment_shader=fragment_source)
    except Exception as exc:
        raise RenderError(f"shader {vertex} + {fragment} failed to build: {exc}") from exc
