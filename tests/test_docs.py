"""The API reference's docstring checks (scripts/build_docs.py; ``make docs`` runs pdoc)."""

import importlib
import importlib.util
import inspect
import pkgutil
from pathlib import Path

import lightamp

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "build_docs.py"
_spec = importlib.util.spec_from_file_location("build_docs", SCRIPT)
build_docs = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(build_docs)
problems = build_docs.docstring_problems


def test_a_well_formed_docstring_has_no_problems():
    doc = inspect.cleandoc("""Summary.

        A paragraph, with :class:`Light` and :meth:`Amplifier.update` (pdoc converts them).

        Parameters
        ----------
        width, height
            image size, pixels: the colon is in the description, not on the entry line.
        mode
            ``"ldr"`` or ``"hdr"``.

        Returns
        -------
        list of Path

        Raises
        ------
        ValueError
            a field is out of range.
        """)
    assert problems(doc) == []


def test_an_entry_with_its_description_after_a_colon_is_a_problem():
    doc = "Summary.\n\nParameters\n----------\nwidth : image width, pixels.\n"
    (found,) = problems(doc)
    assert "'width : image width, pixels.'" in found and "next lines" in found


def test_a_paragraph_after_a_section_is_a_problem():
    doc = ("Summary.\n\nAttributes\n----------\ncolor\n    RGB.\n\n"
           "Fields are checked when\nthe lights are packed.\n")
    found = problems(doc)
    assert len(found) == 2 and all("no description" in p for p in found)


def test_rest_that_pdoc_leaves_as_it_is_is_a_problem():
    assert problems("See :ref:`frames`.") == ["reST role ':ref:`' that pdoc does not convert"]
    assert "directive" in problems("Text.\n\n.. autofunction:: f\n")[0]
    assert problems("A :class:`Light`, :func:`f`, :data:`X`.\n\n.. note:: fine\n") == []


def _public_docstrings():
    """``(name, cleaned docstring)`` of every module, class, function and method defined in
    the reference's packages (``build_docs.MODULES``) and the modules they import: the
    package's own code, without importing a module an optional extra would need."""
    import sys

    for name in build_docs.MODULES:
        importlib.import_module(name)
    names = ["lightamp"] + [m.name for m in pkgutil.walk_packages(lightamp.__path__,
                                                                   "lightamp.")
                            if m.name in sys.modules]
    for name in names:
        module = sys.modules[name]
        yield name, inspect.getdoc(module) or ""
        for attr, obj in vars(module).items():
            if attr.startswith("_") or getattr(obj, "__module__", None) != name:
                continue
            if inspect.isclass(obj) or inspect.isfunction(obj):
                yield f"{name}.{attr}", inspect.getdoc(obj) or ""
            if inspect.isclass(obj):
                for member, value in vars(obj).items():
                    target = value.fget if isinstance(value, property) else value
                    if member == "__init__" or not member.startswith("_"):
                        if inspect.isfunction(target) and target.__doc__:
                            yield f"{name}.{attr}.{member}", inspect.getdoc(target)


def test_every_docstring_in_the_package_renders_well():
    seen = list(_public_docstrings())
    assert len(seen) > 200
    found = [f"{where}: {p}" for where, doc in seen for p in problems(doc)]
    assert not found, "\n".join(found)


def test_what_an_engine_developer_looks_up_is_documented_at_lightamp_core():
    import lightamp.core

    needed = {"Head", "View", "Fov", "Amplifier", "AmplifierLights", "presets", "SpotLight"}
    assert needed <= set(build_docs.CORE_NAMES)
    for name in build_docs.CORE_NAMES:
        assert name in lightamp.core.__all__, name
        assert len(inspect.getdoc(getattr(lightamp.core, name)) or "") > 20, name
