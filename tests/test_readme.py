"""The README's Python examples run (with small example inputs for the names they leave open)."""

import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_blocks_run():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert len(blocks) >= 2
    namespace = {
        "x1": np.array([[0.0, 0.0, 0.0, 0.0]]),
        "x2": np.array([[120.0, 10.0, np.pi, 0.0]]),
        "states": np.array([[-25.0, 0.0, 0.0, 0.0], [25.0, 0.0, np.pi, 0.0]]),
        "u_hat": np.array([[20.0, 0.0, 0.0], [20.0, 0.0, 0.0]]),
    }
    for block in blocks:
        exec(compile(block, str(README), "exec"), namespace)
    assert namespace["filt"](namespace["states"], namespace["u_hat"]).u.shape == (2, 3)


def test_readme_scenario_example_loads():
    import tomllib

    from safewing.scenarios import scenario_from_dict

    blocks = re.findall(r"```toml\n(.*?)```", README.read_text(), flags=re.S)
    assert blocks
    for block in blocks:
        scenario = scenario_from_dict(tomllib.loads(block))
        assert len(scenario.aircraft) == 30 and scenario.sensing.range == 350.0
