"""Problem files: a linear MPC problem in TOML (``examples/*.toml``), read into a
:class:`formctl.linear_problem.LinearMPCProblem`.

::

    name = "cart-pole"
    [system]  # A, B continuous (discretised by python-control c2d, ZOH) unless discrete = true
    A = [[...]]
    B = [[...]]
    dt = 0.05
    discrete = false
    [cost]  # Q, R: a diagonal or a full matrix; terminal = "dare" | "none" | a matrix
    [constraints]  # u_min, u_max, x_min, x_max (inf for none), soft, soft_penalty
    [closed_loop]  # x0, reference, steps, horizon, noise (1-sigma state noise per step)

Errors name the file and the key: ``cartpole.toml: cost.R must be symmetric positive definite;
smallest eigenvalue is -0.1``.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from formctl.linear_problem import LinearMPCProblem

from ..scenario.schema import ScenarioError, located_at_keys

__all__ = ["load_problem"]

_KEYS: dict[str, tuple[str, ...]] = {
    "system": ("A", "B", "dt", "discrete"),
    "cost": ("Q", "R", "terminal"),
    "constraints": ("u_min", "u_max", "x_min", "x_max", "soft", "soft_penalty"),
    "closed_loop": ("x0", "reference", "steps", "horizon", "noise"),
}
_TOP = ("name", "description", *_KEYS)
_REQUIRED = {"system": ("A", "B", "dt"), "cost": ("Q", "R")}


def load_problem(path: str | Path) -> LinearMPCProblem:
    """Read a problem file.

    Parameters
    ----------
    path : str or pathlib.Path
        A TOML problem file (``examples/cartpole.toml``); a file without
        ``name`` takes its stem.

    Returns
    -------
    formctl.linear_problem.LinearMPCProblem

    Raises
    ------
    ScenarioError
        On a file that cannot be read, a TOML syntax error, an unknown or
        missing key, or a value the problem refuses; located at the key.

    Examples
    --------
    >>> from pathlib import Path
    >>> p = load_problem(Path(__file__).parents[2] / "examples" / "cartpole.toml")
    >>> p.name, p.n_states, p.n_inputs, p.horizon
    ('cart-pole', 4, 1, 20)
    """
    path = Path(path)
    source = path.name
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ScenarioError(f"cannot be read: {exc.strerror or exc}", source=source) from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"is not valid TOML: {exc}", source=source) from None
    return problem_from_dict(data, source=source, default_name=path.stem)


def problem_from_dict(
    data: dict[str, Any], *, source: str = "", default_name: str = "problem"
) -> LinearMPCProblem:
    """A problem from parsed TOML (see the module docstring)."""
    for key in data:
        if key not in _TOP:
            raise ScenarioError(
                f"is not a known key; expected one of: {', '.join(_TOP)}", key, source
            )
    tables: dict[str, dict[str, Any]] = {}
    for table, keys in _KEYS.items():
        value = data.get(table, {})
        if not isinstance(value, dict):
            raise ScenarioError("must be a table", table, source)
        for key in value:
            if key not in keys:
                raise ScenarioError(
                    f"is not a known key; expected one of: {', '.join(keys)}",
                    f"{table}.{key}",
                    source,
                )
        for key in _REQUIRED.get(table, ()):
            if key not in value:
                raise ScenarioError("is required", f"{table}.{key}", source)
        tables[table] = value
    system = dict(tables["system"])
    discrete = system.pop("discrete", False)
    if not isinstance(discrete, bool):
        raise ScenarioError("must be true or false", "system.discrete", source)
    kwargs: dict[str, Any] = {**tables["cost"], **tables["constraints"], **tables["closed_loop"]}
    where = {k: f"{t}.{k}" for t in ("cost", "constraints", "closed_loop") for k in tables[t]}
    where |= {"A": "system.A", "B": "system.B", "dt": "system.dt"}
    name = data.get("name", default_name)
    build = LinearMPCProblem if discrete else LinearMPCProblem.from_continuous
    try:
        with located_at_keys(where, rename=where):  # the scenario's locator: "cost.R must be ..."
            return build(name, system["A"], system["B"], system["dt"], **kwargs)
    except ScenarioError as exc:
        raise exc.from_source(source) from None
