"""The README's Python examples run as written."""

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
