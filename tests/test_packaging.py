"""The package metadata: an SPDX license expression with its file (the table form stops
being supported by setuptools after 2027-02-18), and a py.typed marker shipped so users'
type checkers read the hints."""

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def project():
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_license_is_an_spdx_expression_with_its_file():
    meta = project()
    assert meta["project"]["license"] == "MIT"
    files = meta["project"]["license-files"]
    assert files and all((ROOT / f).is_file() for f in files)
    assert "MIT License" in (ROOT / files[0]).read_text()
    requires = meta["build-system"]["requires"]
    assert any(r.replace(" ", "").startswith("setuptools>=7") and
               int(r.split(">=")[1].split(".")[0]) >= 77 for r in requires)


def test_py_typed_is_shipped():
    assert (ROOT / "src" / "lightamp" / "py.typed").is_file()
    data = project()["tool"]["setuptools"]["package-data"]["lightamp"]
    assert "py.typed" in data
