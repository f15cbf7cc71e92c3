"""The README's Python example runs as written and prints what the README says it prints."""

import contextlib
import io
import os
import re
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def python_blocks(markdown: str) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", markdown, flags=re.S | re.M)


def test_readme_example_builds_swaps_the_observer_and_estimates_the_force():
    (block,) = python_blocks((ROOT / "README.md").read_text())
    out = io.StringIO()
    cwd = os.getcwd()
    os.chdir(ROOT)  # the example names the scenario by its path in the repository
    try:
        with contextlib.redirect_stdout(out):
            exec(compile(block, "README.md", "exec"), {"__name__": "readme"})
    finally:
        os.chdir(cwd)
    lines = out.getvalue().splitlines()
    kinds = [line.split()[0] for line in lines if "N in W" in line]
    assert kinds == ["base_joints", "centroid_joints"]
    assert [line.split()[0] for line in lines if "systems" in line] == ["BaseJointsObserver",
                                                                        "CentroidJointsObserver"]
    for line in lines:
        if "N in W" in line:
            force = np.array(line[line.index("[") + 1:line.index("]")].split(), dtype=float)
            # noiseless: the settled estimate is the applied force (the README says within 3 mN)
            np.testing.assert_allclose(force, [-10.0, 5.0, 8.0], atol=3e-3)
