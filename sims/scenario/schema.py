"""The schema engine of scenario files: errors, leaf checks, tables to dataclasses and back.

Every section of a scenario (:mod:`sims.scenario.sections` and the modules
beside it) is a frozen dataclass whose init fields are the keys of its TOML
table.  :func:`build_from_table` checks a table's keys against the fields
(:func:`schema_of`) and constructs the dataclass; :func:`to_plain` turns a
tree of them back into TOML-ready builtins.  Every problem is a
:class:`ScenarioError` that says what is wrong and where
(``"waypoints[3].speed must be > 0, got -1.0"``).

This is the API the sections are written with (and any other file format
that reuses scenario errors, :mod:`sims.qpbench.problem_file`):

* where an error is: :func:`located` (a key or an index),
  :func:`located_at_keys` (a library object's own validation, located at
  the key its message names), :func:`describe_value` (a bad value in words);
* leaf checks, each returning the checked value or raising a
  :class:`ScenarioError` located at ``name``: :func:`check_number`,
  :func:`check_positive`, :func:`check_optional_positive`,
  :func:`check_integer`, :func:`check_choice`, :func:`check_flag`,
  :func:`check_string`, :func:`check_rows`, :func:`check_unused`;
* tables and dataclasses: :func:`schema_of`, :func:`build_from_table`,
  :func:`to_plain`, and :func:`set_frozen` for a frozen section's
  ``__post_init__``.

Examples
--------
>>> check_positive("speed", 3)
3.0
>>> try:
...     with located("waypoints[3]"):
...         check_positive("speed", -1.0)
... except ScenarioError as exc:
...     print(exc)
waypoints[3].speed must be > 0, got -1.0
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import numbers
import re
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import MISSING
from typing import Any

from solvers.exceptions import FormctlError
from solvers.validation import as_positive_int, as_positive_scalar

__all__ = [
    "ScenarioError",
    "build_from_table",
    "check_choice",
    "check_flag",
    "check_integer",
    "check_number",
    "check_optional_positive",
    "check_positive",
    "check_rows",
    "check_string",
    "check_unused",
    "describe_value",
    "located",
    "located_at_keys",
    "schema_of",
    "set_frozen",
    "to_plain",
]


# --- errors ------------------------------------------------------------------------------


class ScenarioError(FormctlError, ValueError):
    """A scenario key is unknown or a value is bad; the message says what and where.

    ``str(error)`` is ``"<source>: <location> <problem>"``, e.g.
    ``"comprehensive.toml: waypoints[3].speed must be > 0, got -1.0"``;
    ``source`` is empty for scenarios built in Python.  The three parts are
    kept as attributes of the same names.

    Parameters
    ----------
    problem : str
        What is wrong (``"must be > 0, got -1.0"``).
    location : str, default ""
        Where, as a dotted path with 0-based indices (``"waypoints[3].speed"``).
    source : str, default ""
        The file (or ``"<name> (overrides)"``) the scenario came from.
    """

    def __init__(self, problem: str, location: str = "", source: str = "") -> None:
        self.problem = problem
        self.location = location
        self.source = source
        text = f"{location} {problem}" if location else problem
        super().__init__(f"{source}: {text}" if source else text)

    def within(self, prefix: str) -> ScenarioError:
        """The same error, located inside ``prefix``.

        Parameters
        ----------
        prefix : str
            A key (``"waypoints[3]"``) or an index (``"[3]"``) the location is inside.

        Returns
        -------
        ScenarioError
            A new error; ``"speed"`` within ``"waypoints[3]"`` is ``"waypoints[3].speed"``.
        """
        if not self.location:
            location = prefix
        elif not prefix or self.location.startswith("["):
            location = prefix + self.location
        else:
            location = f"{prefix}.{self.location}"
        return ScenarioError(self.problem, location, self.source)

    def from_source(self, source: str) -> ScenarioError:
        """The same error, attributed to ``source`` unless it already has one.

        Parameters
        ----------
        source : str
            The file (or other origin) to name in the message.

        Returns
        -------
        ScenarioError
            A new error with the same problem and location.
        """
        return ScenarioError(self.problem, self.location, self.source or source)


@contextmanager
def located(location: str) -> Iterator[None]:
    """Report every error raised inside as located at ``location``.

    A :class:`ScenarioError` raised inside is re-raised located within
    ``location`` (``"waypoints[3]"`` + ``"speed"``); a :class:`TypeError` or
    :class:`ValueError` (a library's validator) becomes a
    :class:`ScenarioError` at ``location``.

    Parameters
    ----------
    location : str
        A key or an indexed key (``"waypoints[3]"``).

    Yields
    ------
    None
        The block runs inside the context.

    Raises
    ------
    ScenarioError
        For any of those errors raised inside.
    """
    try:
        yield
    except ScenarioError as exc:
        raise exc.within(location) from None
    except (TypeError, ValueError) as exc:
        raise _problem(location, exc) from exc


@contextmanager
def located_at_keys(
    keys: Iterable[str], rename: Mapping[str, str] | None = None
) -> Iterator[None]:
    """Errors of a library object built from ``keys``, located at the key they name.

    The library's validators name the argument first (``"fallback must be one
    of ..."``, ``"horizontal_r[1] must be > 0"``), and the scenario's keys are
    those arguments' names (or ``rename`` maps them), so the message is the
    problem and its first word the location; no second check is written here.

    Parameters
    ----------
    keys : iterable of str
        The table's keys that are the object's arguments, under the same names.
    rename : mapping of str to str, optional
        Argument name to key, for arguments named otherwise than their key.

    Yields
    ------
    None
        The block runs inside the context.

    Raises
    ------
    ScenarioError
        For a :class:`TypeError` or :class:`ValueError` raised inside, located
        at the key its message starts with (unlocated when it names none).
    """
    try:
        yield
    except ScenarioError:
        raise
    except (TypeError, ValueError) as exc:
        text = str(exc)
        names = {k: k for k in keys} | dict(rename or {})
        for arg in sorted(names, key=len, reverse=True):
            key = names[arg]
            if text.startswith(arg + " "):
                raise ScenarioError(text[len(arg) + 1 :], key) from exc
            if text.startswith(arg + ".") and " " in text:  # a key of a table
                path, problem = text.split(" ", 1)
                raise ScenarioError(problem, key + path[len(arg) :]) from exc
            if text.startswith(arg + "[") and "] " in text:
                index, problem = text[len(arg) :].split(" ", 1)
                raise ScenarioError(problem, key + index) from exc
        raise ScenarioError(f"is invalid: {text}") from exc


def _problem(name: str, exc: Exception) -> ScenarioError:
    """A validator's message ``"<name> must ..."`` as a problem located at ``name``."""
    text = str(exc)
    head = name.rsplit(".", 1)[-1] + " "
    if text.startswith(head):
        return ScenarioError(text[len(head) :], name)
    return ScenarioError(f"is invalid: {text}", name)


def describe_value(value: Any) -> str:
    """A bad value in words for a message: its type and (short) text, or an array's length.

    Parameters
    ----------
    value : object
        The value as read from the file.

    Returns
    -------
    str
        ``"str 'fast'"``, ``"an array of 2 items"`` or ``"a table"``; text
        longer than 40 characters is cut.

    Examples
    --------
    >>> describe_value("fast"), describe_value([1, 2]), describe_value({})
    ("str 'fast'", 'an array of 2 items', 'a table')
    """
    if isinstance(value, (list, tuple)):
        return f"an array of {len(value)} item{'' if len(value) == 1 else 's'}"
    if isinstance(value, Mapping):
        return "a table"
    text = repr(value)
    return f"{type(value).__name__} {text if len(text) <= 40 else text[:37] + '...'}"


# --- leaf checks: each raises ScenarioError located at `name` ----------------------------


def _leaf(name: str, check: Any, *args: Any, **kwargs: Any) -> Any:
    try:
        return check(name, *args, **kwargs)
    except (TypeError, ValueError) as exc:
        raise _problem(name, exc) from None


def check_number(name: str, value: Any) -> float:
    """``value`` as a finite float (not a bool).

    Parameters
    ----------
    name : str
        The key, for the message.
    value : object
        The value read.

    Returns
    -------
    float

    Raises
    ------
    ScenarioError
        If ``value`` is not a real number or not finite, located at ``name``.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ScenarioError(f"must be a real number, got {describe_value(value)}", name)
    x = float(value)
    if not math.isfinite(x):
        raise ScenarioError(f"must be finite, got {x}", name)
    return x


def check_positive(name: str, value: Any, *, allow_zero: bool = False) -> float:
    """``value`` as a float > 0 (>= 0 with ``allow_zero``).

    Parameters
    ----------
    name : str
        The key, for the message.
    value : object
        The value read.
    allow_zero : bool, default False
        Accept 0.

    Returns
    -------
    float

    Raises
    ------
    ScenarioError
        If ``value`` is not a finite number in range, located at ``name``.
    """
    return _leaf(name, as_positive_scalar, value, allow_zero=allow_zero)


def check_optional_positive(name: str, value: Any) -> float | None:
    """``None`` (unset), or :func:`check_positive` of ``value``.

    Parameters
    ----------
    name : str
        The key, for the message.
    value : object or None
        The value read, ``None`` when the key is not set.

    Returns
    -------
    float or None

    Raises
    ------
    ScenarioError
        If a value is given and is not a finite number > 0, located at ``name``.
    """
    return None if value is None else check_positive(name, value)


def check_integer(name: str, value: Any, minimum: int) -> int:
    """``value`` as an int >= ``minimum``.

    Parameters
    ----------
    name : str
        The key, for the message.
    value : object
        The value read; a float (``20.0``) or a bool is refused.
    minimum : int
        The smallest value accepted.

    Returns
    -------
    int

    Raises
    ------
    ScenarioError
        If ``value`` is not an integer >= ``minimum``, located at ``name``.
    """
    return _leaf(name, as_positive_int, value, minimum)


def check_choice(name: str, value: Any, options: Sequence[str]) -> str:
    """``value``, a string among ``options``.

    Parameters
    ----------
    name : str
        The key, for the message.
    value : object
        The value read.
    options : sequence of str
        The accepted values, listed in the message.

    Returns
    -------
    str

    Raises
    ------
    ScenarioError
        If ``value`` is not one of ``options``, located at ``name``.
    """
    if not isinstance(value, str) or value not in options:
        listed = ", ".join(repr(o) for o in options)
        raise ScenarioError(f"must be one of {listed}, got {describe_value(value)}", name)
    return value


def check_flag(name: str, value: Any) -> bool:
    """``value``, a bool (TOML's ``true`` or ``false``).

    Parameters
    ----------
    name : str
        The key, for the message.
    value : object
        The value read.

    Returns
    -------
    bool

    Raises
    ------
    ScenarioError
        If ``value`` is not a bool (``1`` is not), located at ``name``.
    """
    if not isinstance(value, bool):
        raise ScenarioError(f"must be true or false, got {describe_value(value)}", name)
    return value


def check_string(name: str, value: Any, *, nonempty: bool = False) -> str:
    """``value``, a string (not blank with ``nonempty``).

    Parameters
    ----------
    name : str
        The key, for the message.
    value : object
        The value read.
    nonempty : bool, default False
        Refuse an empty or all-blank string.

    Returns
    -------
    str

    Raises
    ------
    ScenarioError
        If ``value`` is not a string (or is blank with ``nonempty``), located at ``name``.
    """
    if not isinstance(value, str):
        raise ScenarioError(f"must be a string, got {describe_value(value)}", name)
    if nonempty and not value.strip():
        raise ScenarioError("must be a non-empty string, got ''", name)
    return value


def _array(name: str, value: Any, length: int | None = None) -> Sequence[Any]:
    if not isinstance(value, (list, tuple)):
        raise ScenarioError(f"must be an array, got {describe_value(value)}", name)
    if length is not None and len(value) != length:
        raise ScenarioError(f"must be an array of {length} numbers, got {len(value)}", name)
    return value


def check_rows(name: str, value: Any, width: int) -> tuple[tuple[float, ...], ...]:
    """``value``, an array of rows of ``width`` finite numbers, as a tuple of float tuples.

    Parameters
    ----------
    name : str
        The key, for the message.
    value : object
        The value read, an array of arrays.
    width : int
        The length of every row.

    Returns
    -------
    tuple of tuple of float

    Raises
    ------
    ScenarioError
        If ``value`` is not such an array, located at ``name`` or at the bad
        row or entry (``"offsets[1]"``, ``"offsets[1][0]"``).

    Examples
    --------
    >>> check_rows("offsets", [[-5, 0], [0, 5]], 2)
    ((-5.0, 0.0), (0.0, 5.0))
    """
    rows = _array(name, value)
    out = []
    for i, row in enumerate(rows):
        where = f"{name}[{i}]"
        if not isinstance(row, (list, tuple)) or len(row) != width:
            raise ScenarioError(
                f"must be an array of {width} numbers, got {describe_value(row)}", where
            )
        out.append(tuple(check_number(f"{where}[{j}]", v) for j, v in enumerate(row)))
    return tuple(out)


def check_unused(name: str, value: Any, reason: str) -> None:
    """Refuse a key that is set where it has no effect.

    Parameters
    ----------
    name : str
        The key, for the message.
    value : object or None
        The value read, ``None`` when the key is not set.
    reason : str
        Why the key has no effect, completing ``"is not used ..."``
        (``"without tilt_limit_deg"``).

    Raises
    ------
    ScenarioError
        If ``value`` is set, located at ``name``.
    """
    if value is not None:
        raise ScenarioError(f"is not used {reason}; remove it", name)


def set_frozen(obj: Any, **values: Any) -> None:
    """Set fields of a frozen dataclass (its checked values, in ``__post_init__``).

    Parameters
    ----------
    obj : object
        The dataclass instance.
    **values : object
        Field name to the value it gets.
    """
    for key, value in values.items():
        object.__setattr__(obj, key, value)


# --- tables -> dataclasses -------------------------------------------------------------


def schema_of(cls: type) -> dict[str, dataclasses.Field]:
    """The keys a table of ``cls`` (a section's dataclass) may hold.

    Its init fields, internal ones excluded.

    Returns
    -------
    dict of str to dataclasses.Field
        Key to field, in the order of the dataclass.
    """
    return {
        f.name: f
        for f in dataclasses.fields(cls)
        if f.init and not f.metadata.get("internal", False)
    }


def _key_text(key: Any) -> str:
    """A key as it appears in a location: bare when it is a plain name, quoted otherwise.

    Examples
    --------
    >>> _key_text("speed"), _key_text("a b\\n")
    ('speed', "'a b\\\\n'")
    """
    text = str(key)
    if re.fullmatch(r"[A-Za-z0-9_-]{1,60}", text):
        return text
    shown = repr(text)
    return shown if len(shown) <= 60 else shown[:57] + "...'"


def _unknown_key(key: str, known: Sequence[str]) -> ScenarioError:
    close = difflib.get_close_matches(str(key), known, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return ScenarioError(
        f"is not a known key{hint}; expected one of: {', '.join(known)}", _key_text(key)
    )


def build_from_table(cls: type, table: Any, **internal: Any) -> Any:
    """``cls(**table)`` after checking the table's keys against :func:`schema_of`.

    ``cls`` is a section's dataclass.

    Parameters
    ----------
    table : mapping or cls
        The parsed TOML table; a ``cls`` is returned as it is.
    **internal : object
        Init fields of ``cls`` that are not keys of the table (marked
        ``metadata={"internal": True}``), passed on besides it.

    Returns
    -------
    object
        The ``cls`` built from the table.

    Raises
    ------
    ScenarioError
        If ``table`` is not a table, has an unknown key (the message names the
        closest known one) or lacks a required one; and whatever ``cls`` raises.
    """
    if isinstance(table, cls):
        return table
    if not isinstance(table, Mapping):
        raise ScenarioError(f"must be a table, got {describe_value(table)}")
    known = schema_of(cls)
    for key in table:
        if key not in known:
            raise _unknown_key(key, list(known))
    for name, f in known.items():
        if name not in table and f.default is MISSING and f.default_factory is MISSING:
            raise ScenarioError("is required", name)
    return cls(**table, **internal)


def to_plain(value: Any) -> Any:
    """A dataclass tree as TOML-ready builtins; ``None`` (unset) values are left out.

    The inverse of :func:`build_from_table`.

    Parameters
    ----------
    value : object
        A section, a mapping, a sequence or a leaf value.

    Returns
    -------
    object
        Tables (dicts) for dataclasses and mappings, arrays (lists) for tuples
        and lists, leaves as they are.
    """
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {
            name: to_plain(v)
            for name in schema_of(type(value))
            if (v := getattr(value, name)) is not None
        }
    if isinstance(value, Mapping):
        return {str(k): to_plain(v) for k, v in value.items() if v is not None}
    if isinstance(value, (list, tuple)):
        return [to_plain(v) for v in value]
    return value
