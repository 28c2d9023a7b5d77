"""Everything the package reads at run time is declared as package data (a wheel has it)."""

import fnmatch
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "lightamp"


def test_shaders_and_scenarios_are_package_data():
    globs = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"][
        "package-data"]["lightamp"]
    needed = [p for p in (PACKAGE / "render" / "shaders").iterdir() if p.is_file()]
    needed += list((PACKAGE / "scenarios").glob("*.toml"))
    assert len(needed) > 5
    missing = [str(p.relative_to(PACKAGE)) for p in needed
               if not any(fnmatch.fnmatch(str(p.relative_to(PACKAGE)), g) for g in globs)]
    assert not missing, f"not packaged: {missing}"
