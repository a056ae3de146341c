"""A campaign file: one base scenario, a grid, seeds and random samples, validated.

A campaign is a TOML file (``docs/campaign.md``)::

    scenario = "straight"              # shipped name, or a path relative to this file
    seeds = [0, 1, 2, 3]               # every run is flown once per seed (scenario.seed)
    random_seed = 0                    # seed of the [random] draws (default 0)

    [overrides]                        # fixed changes to the base scenario
    duration = 10.0
    "plant.drag" = [0.1, 0.1, 0.2]

    [grid]                             # every combination, dotted scenario keys
    "network.loss" = [0.0, 0.1, 0.3]
    "controller.solver" = ["analytic", "daqp"]

    [random]                           # per sample, drawn from random_seed
    samples = 4
    "plant.mass_scale" = { uniform = [0.8, 1.2] }
    "wind.mean" = { uniform_speed = [0.0, 8.0] }

A dotted key names a key of the scenario (``docs/scenarios.md``) at any depth
(``"controller.solver_settings.eps_abs"``); a bare key is a top-level one
(``duration``).  ``seed`` is set by ``seeds`` only.  :func:`load_campaign`
reads and checks a file into a :class:`CampaignSpec`; every problem is a
:class:`CampaignError` located in the file, e.g.
``camp.toml: grid."network.loss"[2] gives a scenario that is refused: network.loss must
be a probability in [0, 1], got 2.0``.
"""

from __future__ import annotations

import difflib
import math
import numbers
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from solvers.exceptions import FormctlError

__all__ = [
    "DISTRIBUTIONS",
    "CampaignError",
    "CampaignSpec",
    "Distribution",
    "load_campaign",
]

#: The distributions of a ``[random]`` key, each ``{ <name> = [a, b] }`` (``choice``: a list).
DISTRIBUTIONS = ("uniform", "normal", "integers", "choice", "uniform_speed")

_TOP_KEYS = ("name", "description", "scenario", "seeds", "random_seed", "overrides", "grid",
             "random")  # fmt: skip
#: Keys a campaign may not set: ``seed`` comes from ``seeds``, ``name`` keys the scenario.
_RESERVED = ("seed",)


class CampaignError(FormctlError, ValueError):
    """A campaign file that cannot be run; ``str()`` is ``"<file>: <location> <problem>"``.

    The three parts are kept as attributes of the same names.

    Parameters
    ----------
    problem : str
        What is wrong.
    location : str, default ""
        Where in the file (``grid."network.loss"[2]``), empty for the whole file.
    source : str, default ""
        The campaign file.
    """

    def __init__(self, problem: str, location: str = "", source: str = "") -> None:
        self.problem, self.location, self.source = problem, location, source
        text = f"{location} {problem}" if location else problem
        super().__init__(f"{source}: {text}" if source else text)


def key_location(table: str, key: str) -> str:
    """A key of a table as written in the file: quoted when it holds a dot.

    Examples
    --------
    >>> key_location("grid", "network.loss"), key_location("overrides", "duration")
    ('grid."network.loss"', 'overrides.duration')
    """
    shown = f'"{key}"' if not key.replace("_", "").replace("-", "").isalnum() else key
    return f"{table}.{shown}"


def _describe(value: Any) -> str:
    if isinstance(value, list):
        return f"an array of {len(value)} item{'' if len(value) == 1 else 's'}"
    if isinstance(value, Mapping):
        return "a table"
    return f"{type(value).__name__} {value!r}"


def _pair(where: str, value: Any, *, ordered: bool = True) -> tuple[float, float]:
    """Two finite numbers ``[a, b]``; with ``ordered``, ``a <= b``."""
    ok = isinstance(value, (list, tuple)) and len(value) == 2
    if not ok or any(isinstance(v, bool) or not isinstance(v, numbers.Real) for v in value):
        raise CampaignError(f"must be an array of 2 numbers, got {_describe(value)}", where)
    a, b = float(value[0]), float(value[1])
    if not (math.isfinite(a) and math.isfinite(b)):
        raise CampaignError(f"must be finite, got [{a}, {b}]", where)
    if ordered and a > b:
        raise CampaignError(f"must be [low, high] with low <= high, got [{a:g}, {b:g}]", where)
    return a, b


@dataclass(frozen=True)
class Distribution:
    """How one ``[random]`` key is drawn.

    Parameters
    ----------
    kind : str
        One of :data:`DISTRIBUTIONS`:

        ``uniform = [low, high]``
            a float, uniform in ``[low, high)``;
        ``normal = [mean, sigma]``
            a float, normal, ``sigma >= 0``;
        ``integers = [low, high]``
            an integer, uniform in ``low..high`` (both included);
        ``choice = [v1, v2, ...]``
            one of the values, each equally likely;
        ``uniform_speed = [low, high]``
            a horizontal vector ``[north, east, 0]`` [m/s] (``wind.mean``): its
            speed uniform in ``[low, high)`` m/s, ``low >= 0``, its direction
            (where it blows *to*, clockwise from north, as ``formctl simulate
            --wind-direction``) uniform in ``direction_deg``.
    args : tuple
        The numbers (or the choices).
    direction_deg : (float, float), default (0, 360)
        Only with ``uniform_speed``: the range of directions [deg].
    """

    kind: str
    args: tuple[Any, ...]
    direction_deg: tuple[float, float] = (0.0, 360.0)

    def __post_init__(self) -> None:
        if self.kind not in DISTRIBUTIONS:
            raise ValueError(f"kind must be one of {DISTRIBUTIONS}, got {self.kind!r}")
        try:
            args = tuple(self.args)
            if self.kind != "choice":
                args = _pair("args", args, ordered=self.kind != "normal")
            direction = _pair("direction_deg", self.direction_deg)
        except CampaignError as exc:
            raise ValueError(f"{exc.location} {exc.problem}") from None
        problem = _args_problem(self.kind, args)
        if problem:
            raise ValueError(f"{self.kind} {problem}")
        object.__setattr__(self, "args", args)
        object.__setattr__(self, "direction_deg", direction)

    @classmethod
    def from_table(cls, where: str, table: Any) -> Distribution:
        """A distribution from its TOML table, e.g. ``{ uniform = [0.8, 1.2] }``.

        Parameters
        ----------
        where : str
            The table's location in the file, for messages.
        table : object
            The parsed table.

        Returns
        -------
        Distribution

        Raises
        ------
        CampaignError
            If the table does not name exactly one distribution with valid
            arguments, located at ``where``.
        """
        if not isinstance(table, Mapping):
            raise CampaignError(
                f"must be a table naming a distribution ({', '.join(DISTRIBUTIONS)}), e.g. "
                f"{{ uniform = [0.8, 1.2] }}, got {_describe(table)}",
                where,
            )
        kinds = [k for k in table if k in DISTRIBUTIONS]
        extra = [k for k in table if k not in DISTRIBUTIONS and k != "direction_deg"]
        if extra:
            close = difflib.get_close_matches(extra[0], [*DISTRIBUTIONS, "direction_deg"], n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise CampaignError(
                f"is not a distribution{hint}; expected one of {', '.join(DISTRIBUTIONS)}",
                f"{where}.{extra[0]}",
            )
        if len(kinds) != 1:
            raise CampaignError(
                f"must name exactly one distribution ({', '.join(DISTRIBUTIONS)}), got "
                f"{len(kinds)}",
                where,
            )
        kind = kinds[0]
        at = f"{where}.{kind}"
        if "direction_deg" in table and kind != "uniform_speed":
            raise CampaignError(
                "is only used with uniform_speed; remove it", f"{where}.direction_deg"
            )
        if kind == "choice":
            values = table[kind]
            if not isinstance(values, list) or not values:
                raise CampaignError(f"must be a non-empty array, got {_describe(values)}", at)
            args: tuple[Any, ...] = tuple(_axis_values(at, values))
        else:
            args = _pair(at, table[kind], ordered=kind != "normal")
        direction = (0.0, 360.0)
        if "direction_deg" in table:
            direction = _pair(f"{where}.direction_deg", table["direction_deg"])
        problem = _args_problem(kind, args)
        if problem:
            raise CampaignError(problem, at)
        return cls(kind, args, direction)

    def draw(self, rng: Any) -> tuple[Any, dict[str, float]]:
        """One value drawn, and its extra columns.

        Parameters
        ----------
        rng : numpy.random.Generator
            Source of the draw.

        Returns
        -------
        value : float, int, list or object
            The value (a ``[north, east, 0]`` list [m/s] for ``uniform_speed``,
            one of the choices for ``choice``).
        extra : dict of str to float
            ``uniform_speed``: ``{"speed": s, "direction_deg": d}`` [m/s, deg],
            so a report can plot against the speed; empty otherwise.
        """
        a = self.args
        if self.kind == "uniform":
            return float(rng.uniform(a[0], a[1])), {}
        if self.kind == "normal":
            return float(rng.normal(a[0], a[1])), {}
        if self.kind == "integers":
            return int(rng.integers(int(a[0]), int(a[1]), endpoint=True)), {}
        if self.kind == "choice":
            return a[int(rng.integers(len(a)))], {}
        speed = float(rng.uniform(a[0], a[1]))
        direction = float(rng.uniform(*self.direction_deg))
        heading = math.radians(direction)
        vector = [speed * math.cos(heading), speed * math.sin(heading), 0.0]
        return vector, {"speed": speed, "direction_deg": direction}


def _args_problem(kind: str, args: tuple[Any, ...]) -> str | None:
    """What is wrong with the numbers of a distribution, or None."""
    if kind == "choice":
        return None if args else "must hold at least one value"
    if len(args) != 2:
        return f"must be 2 numbers, got {len(args)}"
    if kind == "normal" and args[1] < 0:
        return f"must be [mean, sigma] with sigma >= 0, got sigma = {args[1]:g}"
    if kind == "integers" and any(a != int(a) for a in args):
        return f"must be whole numbers, got {list(args)}"
    if kind == "uniform_speed" and args[0] < 0:
        return f"must be speeds >= 0 m/s, got {args[0]:g}"
    return None


def _axis_values(where: str, values: list[Any]) -> list[Any]:
    """The values of one axis: one type (ints promoted to floats among floats), no repeats."""
    kinds = {
        "number" if isinstance(v, numbers.Real) and not isinstance(v, bool) else type(v).__name__
        for v in values
    }
    if len(kinds) > 1:
        raise CampaignError(f"must hold values of one type, got {', '.join(sorted(kinds))}", where)
    if kinds == {"number"} and any(isinstance(v, float) for v in values):
        values = [float(v) for v in values]
    for i, v in enumerate(values):
        if v in values[:i]:
            raise CampaignError(f"repeats the value {v!r} (each combination runs once)",
                                f"{where}[{i}]")  # fmt: skip
    return values


def _dotted(where: str, key: str) -> str:
    parts = key.split(".")
    if not key or any(not p.strip() for p in parts):
        raise CampaignError('is not a dotted scenario key such as "network.loss"', where)
    if parts[0] in _RESERVED and len(parts) == 1:
        raise CampaignError(f"cannot be set here: {parts[0]} comes from seeds", where)
    return key


@dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign (module docstring, ``docs/campaign.md``).

    Parameters
    ----------
    name : str
        The campaign's name (the file's stem unless given).
    scenario : str
        The base scenario: a shipped name or the path of a file.
    seeds : tuple of int
        The scenario seeds every combination is flown with, >= 0, no repeats, >= 1 seed.
    overrides : tuple of (str, value), default ()
        Fixed dotted-key changes to the base scenario.
    grid : tuple of (str, tuple), default ()
        Axes: dotted key and its values (>= 1, one type, no repeats); every
        combination is run.
    samples : int, default 0
        Random samples per grid combination, >= 0 (0: ``random`` is not drawn).
    random : tuple of (str, Distribution), default ()
        The keys drawn per sample.
    random_seed : int, default 0
        Seed of the draws, >= 0; sample ``i`` of key ``k`` comes from its own
        stream, so adding samples or keys keeps the earlier draws.
    description : str, default ""
        One line for humans.
    source : str, default ""
        The file (for messages).
    """

    name: str
    scenario: str
    seeds: tuple[int, ...]
    overrides: tuple[tuple[str, Any], ...] = ()
    grid: tuple[tuple[str, tuple[Any, ...]], ...] = ()
    samples: int = 0
    random: tuple[tuple[str, Distribution], ...] = ()
    random_seed: int = 0
    description: str = ""
    source: str = ""

    def __post_init__(self) -> None:
        for field in ("name", "scenario"):
            value = getattr(self, field)
            if not isinstance(value, str) or not value.strip():
                raise CampaignError(f"must be a non-empty string, got {_describe(value)}",
                                    field, self.source)  # fmt: skip
        if not isinstance(self.description, str):
            raise CampaignError(f"must be a string, got {_describe(self.description)}",
                                "description", self.source)  # fmt: skip
        seeds = list(self.seeds) if isinstance(self.seeds, (list, tuple)) else None
        if not seeds:
            raise CampaignError(f"must be a non-empty array of integers >= 0, got "
                                f"{_describe(self.seeds)}", "seeds", self.source)  # fmt: skip
        for i, s in enumerate(seeds):
            if isinstance(s, bool) or not isinstance(s, numbers.Integral) or s < 0:
                raise CampaignError(f"must be an integer >= 0, got {_describe(s)}",
                                    f"seeds[{i}]", self.source)  # fmt: skip
            if s in seeds[:i]:
                raise CampaignError(f"repeats the seed {s}", f"seeds[{i}]", self.source)
        object.__setattr__(self, "seeds", tuple(int(s) for s in seeds))
        for field in ("samples", "random_seed"):
            value = getattr(self, field)
            if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 0:
                where = "random.samples" if field == "samples" else field
                raise CampaignError(f"must be an integer >= 0, got {_describe(value)}", where,
                                    self.source)  # fmt: skip
        try:
            self._check_tables()
        except CampaignError as exc:
            raise CampaignError(exc.problem, exc.location, self.source) from None

    def _check_tables(self) -> None:
        """Keys dotted and set once; grid values of one type, no repeats; distributions."""
        overrides = tuple((_dotted(key_location("overrides", k), k), v) for k, v in self.overrides)
        grid = []
        for key, values in self.grid:
            where = key_location("grid", key)
            _dotted(where, key)
            if not isinstance(values, (list, tuple)) or not values:
                raise CampaignError(
                    f"must be a non-empty array of values, got {_describe(values)}", where
                )
            grid.append((key, tuple(_axis_values(where, list(values)))))
        for key, dist in self.random:
            where = key_location("random", key)
            _dotted(where, key)
            if not isinstance(dist, Distribution):
                raise CampaignError(f"must be a Distribution, got {type(dist).__name__}", where)
        seen: dict[str, str] = {}
        for table, entries in (("overrides", overrides), ("grid", grid), ("random", self.random)):
            for key, _ in entries:
                if key in seen:
                    where = key_location(table, key)
                    raise CampaignError(f"is already set in [{seen[key]}]", where)
                seen[key] = table
        object.__setattr__(self, "overrides", overrides)
        object.__setattr__(self, "grid", tuple(grid))
        object.__setattr__(self, "random", tuple(self.random))

    @property
    def axes(self) -> tuple[str, ...]:
        """The keys that vary: the grid's, then the random ones (when samples > 0)."""
        drawn = tuple(k for k, _ in self.random) if self.samples else ()
        return tuple(k for k, _ in self.grid) + drawn

    @property
    def n_runs(self) -> int:
        """Runs the campaign asks for: grid combinations x samples x seeds."""
        n = math.prod(len(v) for _, v in self.grid)
        return n * max(self.samples, 1) * len(self.seeds)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "", name: str = "") -> CampaignSpec:
        """A spec from a parsed campaign document.

        Parameters
        ----------
        data : mapping
            The parsed TOML document (``docs/campaign.md``).
        source : str, default ""
            The file, for messages.
        name : str, default ""
            The campaign's name when the document has none.

        Returns
        -------
        CampaignSpec

        Raises
        ------
        CampaignError
            On an unknown key or a bad value, located in the document.
        """
        try:
            return _from_dict(data, source, name)
        except CampaignError as exc:
            if exc.source:
                raise
            raise CampaignError(exc.problem, exc.location, source) from None


def _table(data: Mapping[str, Any], key: str) -> Mapping[str, Any]:
    table = data.get(key, {})
    if not isinstance(table, Mapping):
        raise CampaignError(f"must be a table ([{key}]), got {_describe(table)}", key)
    return table


def _from_dict(data: Mapping[str, Any], source: str, name: str) -> CampaignSpec:
    for key in data:
        if key not in _TOP_KEYS:
            close = difflib.get_close_matches(key, _TOP_KEYS, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise CampaignError(
                f"is not a known key{hint}; expected one of: {', '.join(_TOP_KEYS)}", key
            )
    if "scenario" not in data:
        raise CampaignError("is required (a shipped scenario name or a file)", "scenario")
    rand = dict(_table(data, "random"))
    samples = rand.pop("samples", 0)
    drawn = [
        (key, Distribution.from_table(key_location("random", key), table))
        for key, table in rand.items()
    ]
    return CampaignSpec(
        name=data.get("name", name or "campaign"),
        description=data.get("description", ""),
        scenario=data["scenario"],
        seeds=data.get("seeds", [0]),
        overrides=tuple(_table(data, "overrides").items()),
        grid=tuple(_table(data, "grid").items()),
        samples=samples,
        random=tuple(drawn),
        random_seed=data.get("random_seed", 0),
        source=source,
    )


def load_campaign(path: str | Path) -> CampaignSpec:
    """Read and check a campaign file.

    A ``scenario`` that is a relative path is taken relative to the campaign
    file's folder (so a campaign and its scenario travel together).

    Parameters
    ----------
    path : str or pathlib.Path
        The campaign file (TOML); without ``name`` the campaign takes its stem.

    Returns
    -------
    CampaignSpec

    Raises
    ------
    CampaignError
        The file cannot be read, is not TOML, or holds an unknown key or a bad
        value (located in the file).  Scenario keys are checked later, when
        the runs are resolved (:func:`sims.campaign.runs.resolve`).
    """
    path = Path(path)
    source = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise CampaignError("does not exist", source=source) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CampaignError(f"cannot be read: {exc}", source=source) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CampaignError(f"is not valid TOML: {exc}", source=source) from None
    scenario = data.get("scenario")
    is_path = isinstance(scenario, str) and (scenario.endswith(".toml") or "/" in scenario)
    if is_path and not Path(str(scenario)).is_absolute():
        data["scenario"] = str(path.parent / str(scenario))
    return CampaignSpec.from_dict(data, source=source, name=path.stem)
