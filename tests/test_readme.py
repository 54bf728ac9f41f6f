"""The README's environment example runs as written."""

from __future__ import annotations

import pathlib
import re

import pytest

README = pathlib.Path(__file__).resolve().parents[1] / "README.md"


def _first_python_block_after(heading: str) -> str:
    section = README.read_text().split(heading, 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


@pytest.mark.slow  # ~40 s: compiles the 1 024-env auto-reset step
def test_the_environment_example_runs():
    namespace: dict = {}
    exec(_first_python_block_after("\n## The environment\n"), namespace)  # noqa: S102
    states = namespace["states"]
    assert states.obs.shape == (1024, 11) and namespace["fixed"].action_size == 2
    assert int(states.pipeline_state.control_steps.max()) == 1
