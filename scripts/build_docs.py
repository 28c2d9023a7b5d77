"""Build the API reference from the docstrings (HTML, with pdoc) and fail on any warning.

Usage: ``python scripts/build_docs.py OUT_DIR`` (``make docs`` writes ``site/api``).

Docstrings use NumPy sections (``Parameters``, ``Attributes``, ``Returns``, ``Raises``)
with reST roles (``:class:`Light```), which pdoc turns into Markdown. Besides pdoc's own
warnings, the build fails on what pdoc would render badly without a word:

- a section entry with text after a colon on its first line (pdoc takes everything up to
  the colon as the name and the rest as a type): put the description on the next lines,
  indented;
- a section entry with no description (often a paragraph left after a section: pdoc
  makes each of its lines a bold list item): give it one, or move the paragraph above;
- a reST construct pdoc leaves as it is (a role such as ``:ref:`` or a directive);
- a public name of ``lightamp.core`` (classes, their public methods and properties,
  functions, ``presets``) without a docstring: an engine developer looks them up there.
"""

from __future__ import annotations

import re
import shutil
import sys
import warnings
from pathlib import Path

#: The pages: the package, each subpackage (its ``__all__`` is its API) and the command.
MODULES = ("lightamp", "lightamp.core", "lightamp.scene", "lightamp.render",
           "lightamp.tracking", "lightamp.tools", "lightamp.safety", "lightamp.outputs",
           "lightamp.scenarios", "lightamp.cli")
#: Where every public name must have a docstring.
FULLY_DOCUMENTED = ("lightamp.core",)
#: What must be documented at ``lightamp.core`` (the names an engine developer needs).
CORE_NAMES = ("Head", "View", "Fov", "HMDProfile", "Amplifier", "Light", "DirectionalLight",
              "PointLight", "SpotLight", "Beam", "AmplifierLights", "LightTable", "presets")
DOCFORMAT = "numpy"

ENTRY_SECTIONS = ("Parameters", "Other Parameters", "Attributes", "Returns", "Yields",
                  "Raises", "Warns", "Receives")
_SECTION = re.compile(r"^([A-Z][A-Za-z ]+)\n---+\n", flags=re.M)
_ROLE = re.compile(r"(?<![`\w]):[a-z]+(?::[a-z]+)?:`")
_DIRECTIVE = re.compile(r"^\s*\.\. [a-z-]+::", flags=re.M)
_KNOWN_DIRECTIVES = ("note", "warning", "danger", "tip", "important", "hint", "caution",
                     "attention", "error", "versionadded", "versionchanged", "deprecated",
                     "seealso", "math", "code-block", "include")


def docstring_problems(doc: str) -> list[str]:
    """What pdoc would render badly in one (cleaned) docstring: one line per problem."""
    problems = []
    parts = _SECTION.split(doc)
    for heading, body in zip(parts[1::2], parts[2::2], strict=True):
        if heading not in ENTRY_SECTIONS:
            continue
        entries: list[list[str]] = []
        for line in body.split("\n"):
            if not line.strip():
                if entries and entries[-1] and not line.startswith(" "):
                    entries.append([])          # a blank line ends an entry
                continue
            if line.startswith((" ", "\t")):
                if entries and entries[-1]:
                    entries[-1].append(line)
            else:
                entries.append([line])
        for entry in (e for e in entries if e):
            first = entry[0].strip()
            if ":" in first:
                problems.append(f"{heading}: {first[:60]!r}: text after a colon on the "
                                "entry line; put the description on the next lines, indented")
            elif len(entry) == 1 and heading not in ("Returns", "Yields", "Raises", "Warns"):
                problems.append(f"{heading}: {first[:60]!r} has no description (a paragraph "
                                "after the section? move it above the section)")
    for m in _ROLE.finditer(doc):
        role = m.group(0)
        if role[1:-2].split(":")[-1] not in ("mod", "func", "data", "const", "class", "meth",
                                             "attr", "exc", "obj", "math"):
            problems.append(f"reST role {role!r} that pdoc does not convert")
    for m in _DIRECTIVE.finditer(doc):
        name = m.group(0).strip()[3:-2]
        if name not in _KNOWN_DIRECTIVES:
            problems.append(f"reST directive {m.group(0).strip()!r} that pdoc does not convert")
    return problems


def _public_members(obj):
    """``(qualname, doc object)`` of ``obj``'s members that a page shows, recursively."""
    import pdoc.doc

    for member in obj.members.values():
        if member.name.startswith("_") and member.name != "__init__":
            continue
        yield member
        if isinstance(member, pdoc.doc.Class):
            yield from _public_members(member)


def api_problems(modules) -> list[str]:
    """Docstring problems of every documented object of ``modules`` (pdoc Modules)."""
    import pdoc.doc

    problems: list[str] = []
    seen: set[tuple[str, str]] = set()        # (where it is defined, problem): report once

    def report(where: str, defined: tuple[str, str], problem: str) -> None:
        if (f"{defined}", problem) not in seen:
            seen.add((f"{defined}", problem))
            problems.append(f"{where}: {problem}")

    for module in modules:
        fully = module.modulename in FULLY_DOCUMENTED
        for p in docstring_problems(module.docstring):
            report(module.modulename, (module.modulename, ""), p)
        for member in _public_members(module):
            where = f"{module.modulename}.{member.qualname}"
            for p in docstring_problems(member.docstring):
                report(where, member.taken_from, p)
            if (fully and not member.docstring.strip() and member.name != "__init__"
                    and not isinstance(member, pdoc.doc.Variable)):
                report(where, member.taken_from, "no docstring")
        if module.modulename == "lightamp.core":
            shown = set(module.members) | {m.name for m in module.submodules}
            for name in CORE_NAMES:
                if name not in shown:
                    problems.append(f"lightamp.core: {name} is not documented there")
            for sub in module.submodules:
                for member in _public_members(sub):
                    if not member.docstring.strip() and not isinstance(member,
                                                                       pdoc.doc.Variable):
                        report(f"{sub.modulename}.{member.qualname}", member.taken_from,
                               "no docstring")
    return problems


def build(out_dir: Path) -> list[str]:
    """Write the HTML reference into ``out_dir`` (replacing an earlier build there, so no
    page of a removed module stays); return the problems found (empty: good)."""
    import pdoc
    import pdoc.doc
    import pdoc.render

    if out_dir.exists():
        if any(out_dir.iterdir()) and not (out_dir / "index.html").is_file():
            return [f"{out_dir} is not empty and holds no earlier build: not replacing it"]
        shutil.rmtree(out_dir)

    pdoc.render.configure(docformat=DOCFORMAT, show_source=True,
                          footer_text="lightamp API reference")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        modules = [pdoc.doc.Module.from_name(name) for name in MODULES]
        problems = api_problems(modules)
        pdoc.pdoc(*MODULES, output_directory=out_dir)
    problems += [f"warning: {w.filename}:{w.lineno}: {w.message}" for w in caught]
    return problems


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: build_docs.py OUT_DIR", file=sys.stderr)
        return 2
    out = Path(argv[0])
    problems = build(out)
    if problems:
        print(f"API reference: {len(problems)} problem(s):", file=sys.stderr)
        for p in problems:
            print(f"  {p}", file=sys.stderr)
        return 1
    print(f"API reference written to {out}/index.html")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
