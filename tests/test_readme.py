"""The README's Python examples run as written."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_blocks_run():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert blocks, "README has no python example"
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, str(README), "exec"), namespace)
    # The example's plan moves the follower toward x = 5 m: positive pitch-axis
    # command in the normalised units of eq. 43 (M~theta drives x'''').
    assert np.all(np.isfinite(namespace["plan"].first))
    assert namespace["plan"].first[0] > 0
