"""Scenario files: the shipped ones, reading a file, writing one back.

:func:`load_scenario` reads a scenario with :mod:`tomllib` and validates it
into a :class:`~sims.scenario.Scenario`; :func:`dumps` writes one with
``tomli-w``, so that :func:`load_scenario` reads it back equal.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import tomli_w

from .document import Scenario
from .schema import ScenarioError

__all__ = ["available_scenarios", "dumps", "load_scenario"]

_SCENARIO_DIR = "scenarios"


def _packaged() -> Any:
    return resources.files("sims").joinpath(_SCENARIO_DIR)


def available_scenarios() -> list[str]:
    """Names of the scenarios shipped in ``sims/scenarios/``, sorted.

    Returns
    -------
    list of str
        The bare names :func:`load_scenario` accepts (``"hover"``, ...).

    Examples
    --------
    >>> {"comprehensive", "hover", "straight", "turn"} <= set(available_scenarios())
    True
    """
    return sorted(
        p.name.removesuffix(".toml") for p in _packaged().iterdir() if p.name.endswith(".toml")
    )


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Read and validate a scenario.

    Parameters
    ----------
    name_or_path : str or pathlib.Path
        A bare name (no ``/`` and no ``.toml``) is looked up in the shipped
        scenarios (:func:`available_scenarios`); anything else is a path to a
        TOML file.  A file without ``name`` takes its stem.

    Returns
    -------
    Scenario
        The validated scenario, its ``source`` the file's name.

    Raises
    ------
    ScenarioError
        If a bare name is not shipped, the path cannot be read (missing, a
        folder, no permission, not UTF-8 text), the file is not valid TOML, or
        the scenario is invalid (the message starts with the file name).

    Examples
    --------
    >>> load_scenario("hover").duration
    10.0
    """
    if isinstance(name_or_path, str) and _is_bare_name(name_or_path):
        resource = _packaged().joinpath(f"{name_or_path}.toml")
        if not resource.is_file():
            raise ScenarioError(
                f"unknown scenario {name_or_path!r}; shipped: "
                f"{', '.join(available_scenarios())} (or give a path to a .toml file)"
            )
        text, source, stem = resource.read_text(encoding="utf-8"), resource.name, name_or_path
    else:
        path = Path(name_or_path)
        text, source, stem = _read(path), str(path), path.stem
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"is not valid TOML: {exc}", source=source) from None
    data.setdefault("name", stem)
    return Scenario.from_dict(data, source=source)


def _read(path: Path) -> str:
    """The text of a scenario file, every failure a one-line :class:`ScenarioError`."""
    if path.is_dir():
        raise ScenarioError("is a folder, not a scenario file (.toml)", source=str(path))
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError("does not exist", source=str(path)) from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"is not UTF-8 text: {exc.reason}", source=str(path)) from None
    except OSError as exc:
        raise ScenarioError(f"cannot be read: {exc.strerror or exc}", source=str(path)) from None


def _is_bare_name(text: str) -> bool:
    return not text.endswith(".toml") and "/" not in text and "\\" not in text


def dumps(data: Mapping[str, Any]) -> str:
    """A scenario's :meth:`~sims.scenario.Scenario.to_dict` as a TOML document.

    Parameters
    ----------
    data : mapping
        The scenario as plain data (:meth:`~sims.scenario.Scenario.to_dict`).

    Returns
    -------
    str
        TOML text that :func:`load_scenario` reads back to an equal scenario.
    """
    return tomli_w.dumps(data)
