"""The README's Python examples run as written, and the docs link only inside the repository."""

import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_examples_run():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert blocks, "README has no Python example"
    namespaces = []
    for code in blocks:
        namespaces.append({})
        exec(compile(code, str(README), "exec"), namespaces[-1])
    core = next(ns for ns in namespaces if "effective" in ns)
    effective = core["effective"]
    assert effective.shape == (3,) and np.all(np.isfinite(effective))
    assert effective[0] > 5.0          # the lamp's beam passes the head: amplified above base


def test_readme_head_node_example_rides_the_cabin():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    code = next(b for b in blocks if "HeadNode" in b)
    namespace: dict = {}
    exec(compile(code, str(README), "exec"), namespace)
    np.testing.assert_allclose(namespace["state"].head.position, (2.0, 1.7, 0.0), atol=1e-12)


def test_readme_views_and_targets_example_draws_both_eyes():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    code = next(b for b in blocks if "OffscreenTarget" in b)
    namespace: dict = {}
    exec(compile(code, str(README), "exec"), namespace)
    image = namespace["image"]
    assert image.shape == (48, 128, 3) and image.dtype == np.uint8
    assert image[:, :64].max() > 50 and image[:, 64:].max() > 50     # the ball in each eye


# ---- links: the README and docs/ link only to files inside the repository ----

ROOT = README.parent
#: Inline links and images ``[text](target)`` / ``![alt](target "title")``, and reference
#: definitions ``[name]: target``.
INLINE_LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
REFERENCE_LINK = re.compile(r"^\s{0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s.*)?$", flags=re.M)
WEB = ("http://", "https://", "mailto:")


def doc_files() -> list[Path]:
    return [README, *sorted((ROOT / "docs").rglob("*.md"))]


def link_targets(markdown: str) -> list[str]:
    """Every link target in ``markdown``, outside fenced code blocks and inline code."""
    text = re.sub(r"^(```|~~~).*?^\1", "", markdown, flags=re.S | re.M)
    text = re.sub(r"`[^`\n]*`", "", text)
    return INLINE_LINK.findall(text) + REFERENCE_LINK.findall(text)


def heading_anchors(markdown: str) -> set[str]:
    """The anchors GitHub makes for the headings of ``markdown`` (lowercase, punctuation
    dropped, spaces to hyphens)."""
    text = re.sub(r"^(```|~~~).*?^\1", "", markdown, flags=re.S | re.M)
    anchors = set()
    for title in re.findall(r"^#{1,6}\s+(.+?)\s*#*\s*$", text, flags=re.M):
        slug = re.sub(r"[^\w\- ]", "", title.replace("`", "").lower()).replace(" ", "-")
        anchors.add(slug)
    return anchors


def link_problem(source: Path, target: str, root: Path = ROOT) -> str | None:
    """Why ``target`` (a link in ``source``) is not a link to a file in the repository at
    ``root``, or None when it is one (web addresses are allowed)."""
    if target.startswith(WEB):
        return None
    if re.match(r"^[a-z][a-z0-9+.-]*:", target, flags=re.I):
        return f"{target}: not a file in the repository"
    path_part, _, anchor = target.partition("#")
    path = (source.parent / path_part).resolve() if path_part else source.resolve()
    if not path.is_relative_to(root.resolve()):
        return f"{target}: outside the repository"
    if not path.exists():
        return f"{target}: no such file"
    if anchor and path.suffix == ".md" and anchor not in heading_anchors(path.read_text()):
        return f"{target}: no heading #{anchor} in {path.name}"
    return None


def test_docs_link_only_files_inside_the_repository():
    files = doc_files()
    assert len(files) > 3
    problems = [f"{source.relative_to(ROOT)}: {why}"
                for source in files for target in link_targets(source.read_text())
                if (why := link_problem(source, target)) is not None]
    assert not problems, "\n".join(problems)


def test_every_page_in_docs_is_linked_from_the_readme():
    linked = {(README.parent / t.partition("#")[0]).resolve()
              for t in link_targets(README.read_text()) if not t.startswith(WEB)}
    pages = sorted((ROOT / "docs").rglob("*.md"))
    assert len(pages) > 3
    missing = [str(p.relative_to(ROOT)) for p in pages if p.resolve() not in linked]
    assert not missing, f"not linked from README.md: {missing}"


def test_the_link_check_catches_bad_links(tmp_path):
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "a.md").write_text("# A title\n")
    page = tmp_path / "README.md"
    text = ("[ok](docs/a.md) [anchor](docs/a.md#a-title) ![img](docs/missing.png)\n"
            "[out](../shared/SPEC.md) [abs](/etc/passwd) [file](file:///etc/hosts)\n"
            "[bad anchor](docs/a.md#nothing) [web](https://example.org/x)\n"
            "`[in code](../x.md)`\n```\n[in a block](../y.md)\n```\n[ref]: ../z.md\n")
    targets = link_targets(text)
    assert "../x.md" not in targets and "../y.md" not in targets
    why = {t: link_problem(page, t, root=tmp_path) for t in targets}
    assert why["docs/a.md"] is None and why["docs/a.md#a-title"] is None
    assert why["https://example.org/x"] is None
    assert "no such file" in why["docs/missing.png"]
    assert "outside the repository" in why["../shared/SPEC.md"]
    assert "outside the repository" in why["/etc/passwd"]
    assert "not a file" in why["file:///etc/hosts"]
    assert "no heading" in why["docs/a.md#nothing"]
    assert "outside the repository" in why["../z.md"]


#: What would point outside the project at the developers' notes: their paths, the name of
#: their contract file, or its numbered sections.
OUTSIDE_REFERENCE = re.compile(r"\.\./shared\b|/work/shared|\bSPEC\.md|\bSPEC ?§|\bthe SPEC\b")


def test_nothing_refers_to_files_outside_the_repository():
    here = Path(__file__).resolve()
    files = [README, ROOT / "Makefile", ROOT / "pyproject.toml"]
    for folder, patterns in (("docs", ("*.md",)), ("src", ("*.py", "*.vert", "*.frag", "*.toml")),
                             ("tests", ("*.py",)), ("benchmarks", ("*.py",)),
                             ("scripts", ("*.sh", "*.py")), (".ci", ("*",))):
        for pattern in patterns:
            files += [p for p in (ROOT / folder).rglob(pattern) if p.is_file()]
    found = [f"{p.relative_to(ROOT)}:{n}: {line.strip()}"
             for p in files if p.resolve() != here
             for n, line in enumerate(p.read_text(errors="replace").splitlines(), 1)
             if OUTSIDE_REFERENCE.search(line)]
    assert len(files) > 30
    assert not found, "refers outside the repository:\n" + "\n".join(found)


def test_the_outside_reference_check_matches():
    assert OUTSIDE_REFERENCE.search("see ../shared/SPEC.md")
    assert OUTSIDE_REFERENCE.search("the terms of SPEC §3")
    assert not OUTSIDE_REFERENCE.search("#if SPECULAR")
    assert not OUTSIDE_REFERENCE.search('metavar="SPEC"')


def test_every_dependency_is_justified_in_the_readme():
    """Each package pyproject.toml installs (dependencies and extras) is named in the
    README's Dependencies section, which says why it is there."""
    import tomllib

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    specs = list(project["dependencies"])
    for extra in project.get("optional-dependencies", {}).values():
        specs += extra
    names = {re.split(r"[<>=!~\[; ]", spec, maxsplit=1)[0].strip().lower() for spec in specs}
    names.discard("lightamp")
    text = README.read_text()
    section = text[text.index("## Dependencies"):]
    section = section[:section.index("\n## ", 3)].lower()
    assert len(names) > 10
    missing = sorted(n for n in names if not re.search(rf"(?<![\w-]){re.escape(n)}(?![\w-])",
                                                       section))
    assert not missing, f"in pyproject.toml but not in the README's Dependencies: {missing}"
