"""The README's Python examples run as written, and its test commands are CI's."""

from __future__ import annotations

import re
import shlex
import tomllib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
CI = ROOT / ".ci" / "run"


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


def _quick_start_commands() -> list[str]:
    """The test commands of the README's Quick start, in order."""
    section = README.read_text().split("## Quick start", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```bash\n(.*?)```", section, flags=re.S)
    return [line for block in blocks for line in block.splitlines() if "-m pytest" in line]


def _marker_expression(command: str) -> str | None:
    args = shlex.split(command.split("&&")[-1])
    return args[args.index("-m", args.index("pytest")) + 1] if args.count("-m") > 1 else None


def test_ci_runs_the_readmes_test_commands_verbatim():
    # The quick tier (the default run) and then the other tiers, as the README says.
    commands = _quick_start_commands()
    assert len(commands) == 2, commands
    assert _marker_expression(commands[0]) is None
    assert _marker_expression(commands[1]) is not None
    ci = [line for line in CI.read_text().splitlines() if "-m pytest" in line]
    assert ci == commands


def test_the_tiers_ci_adds_are_exactly_what_the_default_run_leaves_out():
    # Default "not a and not b ...", CI's second run "a or b ...": complements, so
    # that CI runs every test once; and every tier is a registered marker.
    options = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]
    args = shlex.split(options["ini_options"]["addopts"])
    default = args[args.index("-m") + 1]
    assert re.fullmatch(r"not \w+(?: and not \w+)*", default), default
    tiers = re.findall(r"not (\w+)", default)
    extra = _marker_expression(_quick_start_commands()[1])
    assert extra == " or ".join(tiers)
    registered = {m.split(":")[0] for m in options["ini_options"]["markers"]}
    assert set(tiers) <= registered
