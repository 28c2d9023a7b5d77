"""No test is skipped: a missing dependency is a failure that says what to install.

The one exception the project allows is the OpenXR runtime test on a machine without a
runtime, skipped with the reason ``no OpenXR runtime``.
"""

import re
from pathlib import Path

TESTS = Path(__file__).resolve().parent
# Spelled in pieces so that this file does not match itself.
SKIP = re.compile(r"pytest\.sk" r"ip|mark\.sk" r"ip|importor" r"skip|skip" r"if")
ALLOWED_REASON = "no OpenXR runtime"


def skip_lines(text: str) -> list[tuple[int, str]]:
    """``(line number, line)`` of each skip in ``text`` that is not the OpenXR exception."""
    return [(n, line.strip()) for n, line in enumerate(text.splitlines(), 1)
            if SKIP.search(line) and ALLOWED_REASON not in line]


def test_no_test_file_skips():
    found = [f"{path.relative_to(TESTS.parent)}:{n}: {line}"
             for path in sorted(TESTS.rglob("*.py"))
             for n, line in skip_lines(path.read_text())]
    assert not found, "tests must fail, not skip:\n" + "\n".join(found)


def test_the_check_finds_a_skip():
    assert skip_lines("    pytest." + "skip('no GL')\n") == [(1, "pytest." + "skip('no GL')")]
    assert skip_lines("@pytest.mark." + "skip" + "if(True, reason='x')")
    assert skip_lines("glfw = pytest.importor" + "skip('glfw')")
    assert not skip_lines(f"pytest.{'skip'}('{ALLOWED_REASON}')")
    assert not skip_lines("raw = x[60:]  # skip the first second (warm-up)")


def test_a_skip_at_run_time_fails_the_suite(tmp_path):
    """tests/conftest.py turns any skip but the OpenXR one into a failure."""
    import shutil
    import subprocess
    import sys

    shutil.copy(TESTS / "conftest.py", tmp_path / "conftest.py")
    skip = "pytest." + "skip"
    (tmp_path / "test_sample.py").write_text(
        "import pytest\n\n"
        f"def test_missing_dependency():\n    {skip}('no GL')\n\n"
        f"def test_openxr():\n    {skip}('{ALLOWED_REASON}')\n\n"
        "def test_fine():\n    pass\n")
    run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                          str(tmp_path)], capture_output=True, text=True, cwd=tmp_path,
                         timeout=120)
    out = run.stdout + run.stderr
    assert run.returncode == 1, out
    assert "1 failed, 1 passed, 1 skipped" in out, out
    assert "FAILED test_sample.py::test_missing_dependency" in out, out
