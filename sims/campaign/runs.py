"""A campaign's runs: every grid combination x random sample x seed, resolved and named.

:func:`resolve` applies the campaign's overrides, one grid combination, one
random sample and one seed to the base scenario and validates the result (a
:class:`~sims.scenario.Scenario`), on the machine that starts the campaign,
before anything flies: a value the scenario refuses is a campaign error
located at the campaign key that gave it.

A run's id is the first 16 hex digits of the SHA-256 of the canonical JSON
(sorted keys, no spaces) of ``{"scenario": <resolved scenario, to_dict()>,
"code": <code version>}`` (:mod:`sims.campaign.version`): two runs with the
same id fly the same scenario with the same code, so a result found under an
id is that run's result, whichever campaign or worker produced it.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..scenario import Scenario, ScenarioError, load_scenario
from ..scenario.work import check_work
from .spec import CampaignError, CampaignSpec, key_location
from .version import code_version

__all__ = ["Resolved", "Run", "apply_keys", "canonical_json", "resolve", "run_id"]


def canonical_json(data: Any) -> str:
    """``data`` as JSON with sorted keys and no spaces: equal data, equal text.

    Parameters
    ----------
    data : object
        Plain JSON data (no NaN).

    Returns
    -------
    str

    Examples
    --------
    >>> canonical_json({"b": [1, 2.5], "a": "x"})
    '{"a":"x","b":[1,2.5]}'
    """
    return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)


def run_id(scenario: Mapping[str, Any], version: str) -> str:
    """The id of a run: 16 hex digits of SHA-256 of its resolved scenario and code version.

    Parameters
    ----------
    scenario : mapping
        The resolved scenario (``Scenario.to_dict()``).
    version : str
        The code version.

    Returns
    -------
    str
    """
    text = canonical_json({"scenario": scenario, "code": version})
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Run:
    """One resolved run of a campaign.

    Parameters
    ----------
    run_id : str
        :func:`run_id` of ``scenario``.
    params : dict
        The varied values, by axis (dotted key; a ``uniform_speed`` key adds
        ``<key>.speed`` [m/s] and ``<key>.direction_deg`` [deg]).
    seed : int
        The scenario seed.
    sample : int or None
        The random sample, None without ``[random]`` samples.
    scenario : dict
        The resolved scenario, :meth:`Scenario.to_dict` (what the worker flies).
    """

    run_id: str
    params: dict[str, Any]
    seed: int
    sample: int | None
    scenario: dict[str, Any]


@dataclass(frozen=True)
class Resolved:
    """The runs of a campaign, in campaign order, each id once.

    Parameters
    ----------
    runs : tuple of Run
        The runs.
    duplicates : int
        Combinations that resolved to a run already listed (random choices
        that coincide) and are therefore flown once.
    code_version : str
        The code version the ids were made with
        (:func:`~sims.campaign.version.code_version`).
    """

    runs: tuple[Run, ...]
    duplicates: int
    code_version: str


def apply_keys(data: dict[str, Any], values: Mapping[str, Any]) -> dict[str, Any]:
    """``data`` (a scenario's ``to_dict()``) with dotted keys set; ``data`` is not changed.

    Parameters
    ----------
    data : dict
        Plain scenario data.
    values : mapping
        Dotted key (``"network.loss"``) -> value.

    Returns
    -------
    dict
        A new dict.

    Raises
    ------
    ScenarioError
        If a key goes through a value that is not a table.

    Examples
    --------
    >>> apply_keys({"network": {"loss": 0.0}, "seed": 0}, {"network.loss": 0.1, "seed": 3})
    {'network': {'loss': 0.1}, 'seed': 3}
    """
    out = json.loads(json.dumps(data))  # a deep copy of plain data
    for key, value in values.items():
        node = out
        *parents, leaf = key.split(".")
        for i, part in enumerate(parents):
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                where = ".".join(parents[: i + 1])
                raise ScenarioError(f"is not a table, so {key!r} cannot be set in it", where)
            node = child
        node[leaf] = value
    return out


def _build(base: dict[str, Any], values: Mapping[str, Any], source: str) -> Scenario:
    scenario = Scenario.from_dict(apply_keys(base, values), source=source)
    check_work(scenario)
    return scenario


def _located(exc: Exception, where: str, source: str) -> CampaignError:
    """``exc`` at ``where`` in the campaign file; a scenario error keeps its own location."""
    if isinstance(exc, ScenarioError):
        text = f"{exc.location} {exc.problem}" if exc.location else exc.problem
    else:
        text = str(exc)
    return CampaignError(f"gives a scenario that is refused: {text}", where, source)


def _draw_stream(spec: CampaignSpec, sample: int, key: str) -> np.random.Generator:
    """The generator of one key's draw in one sample (independent of the other keys)."""
    tag = int.from_bytes(hashlib.sha256(key.encode()).digest()[:8], "little")
    return np.random.default_rng([spec.random_seed, sample, tag])


def _samples(spec: CampaignSpec) -> list[tuple[int | None, dict[str, Any], dict[str, Any]]]:
    """Per sample: its number, the scenario values drawn and the table columns."""
    if not spec.samples or not spec.random:
        return [(None, {}, {})]
    out: list[tuple[int | None, dict[str, Any], dict[str, Any]]] = []
    for i in range(spec.samples):
        values, columns = {}, {}
        for key, dist in spec.random:
            value, extra = dist.draw(_draw_stream(spec, i, key))
            values[key] = value
            columns[key] = value
            columns.update({f"{key}.{name}": x for name, x in extra.items()})
        out.append((i, values, columns))
    return out


def resolve(spec: CampaignSpec) -> Resolved:
    """Every run of ``spec``, validated, with its id.

    Parameters
    ----------
    spec : CampaignSpec
        The campaign.

    Returns
    -------
    Resolved

    Raises
    ------
    CampaignError
        The base scenario cannot be loaded, or a value (or a combination) is
        refused by the scenario: located at the campaign key, with the
        scenario's own message.
    """
    src = spec.source
    try:
        base_scenario = load_scenario(spec.scenario)
    except ScenarioError as exc:
        raise _located(exc, "scenario", src) from None
    name = base_scenario.source or base_scenario.name
    base = base_scenario.to_dict()
    fixed = dict(spec.overrides)
    try:
        base = _build(base, fixed, f"{name} (campaign overrides)").to_dict()
    except (ScenarioError, ValueError) as exc:
        where = "overrides" if len(fixed) != 1 else key_location("overrides", next(iter(fixed)))
        raise _located(exc, where, src) from None
    # Each value alone first, so that a bad one is named by its own key and index.
    for key, axis in spec.grid:
        for i, v in enumerate(axis):
            try:
                _build(base, {key: v}, name)
            except (ScenarioError, ValueError) as exc:
                raise _located(exc, f"{key_location('grid', key)}[{i}]", src) from None
    version = code_version()
    keys = [k for k, _ in spec.grid]
    runs: dict[str, Run] = {}
    duplicates = 0
    for combo in itertools.product(*(v for _, v in spec.grid)):
        point = dict(zip(keys, combo, strict=True))
        for sample, drawn, columns in _samples(spec):
            for seed in spec.seeds:
                values = {**point, **drawn, "seed": seed}
                try:
                    scenario = _build(base, values, name)
                except (ScenarioError, ValueError) as exc:
                    shown = ", ".join(f"{k} = {v!r}" for k, v in {**point, **drawn}.items())
                    where = f"grid/random combination ({shown})"
                    raise _located(exc, where, src) from None
                data = scenario.to_dict()
                rid = run_id(data, version)
                if rid in runs:
                    duplicates += 1
                    continue
                runs[rid] = Run(rid, {**point, **columns}, seed, sample, data)
    return Resolved(tuple(runs.values()), duplicates, version)
