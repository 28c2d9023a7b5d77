"""The README's Python examples run as written."""

import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_examples_run():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert blocks, "README has no Python example"
    for code in blocks:
        namespace: dict = {}
        exec(compile(code, str(README), "exec"), namespace)
    effective = namespace["effective"]
    assert effective.shape == (3,) and np.all(np.isfinite(effective))
    assert effective[0] > 5.0          # the lamp's beam passes the viewer: amplified above base
