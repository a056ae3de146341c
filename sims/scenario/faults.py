"""``[network]``: the communication faults of a run, and how followers treat them.

The paper's network is perfect (Section 2).  This section makes it lose,
delay and reorder messages (:class:`sims.network.channels.FaultChannel`), take links
down for time windows (``[[network.outages]]``), change the topology in
flight (``[[network.switches]]``), override any of that per link
(``[[network.links]]``), and chooses what the followers make of old and
missing messages (:class:`formctl.stale.StaleMessages`).  Every draw comes
from the scenario's ``seed``.  Keys and defaults: ``docs/scenarios.md``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from formctl.consensus import Topology
from formctl.stale import COMPENSATIONS, StaleMessages

from ..network.channels import Channel, FaultChannel, IdealChannel, LinkFault, Outage
from .schema import (
    ScenarioError,
    build_from_table,
    check_choice,
    check_optional_positive,
    check_positive,
    describe_value,
    located,
    located_at_keys,
    set_frozen,
)
from .sections import TopologySection

__all__ = ["NetworkLink", "NetworkOutage", "NetworkSection", "TopologySwitch", "node"]

_STALE: dict[str, Any] = {f.name: f.default for f in dataclasses.fields(StaleMessages)}
_STALE_KEYS = ("compensation", "max_state_age", "max_trajectory_age")


def node(name: str, value: Any, n_followers: int) -> int | None:
    """A sender or receiver of the scenario as a node number (``None``: any).

    Parameters
    ----------
    name : str
        The key (``"sender"``, ``"receiver"``), for the message.
    value : {"leader", "*"} or int
        ``"leader"``, a follower number ``k`` (1-based, as in the paper) or
        ``"*"`` (any node).
    n_followers : int
        Number of followers ``N_F`` of the formation.

    Returns
    -------
    int or None
        Node ``N_F`` for the leader, ``k - 1`` for follower ``k``, ``None``
        for any node.

    Raises
    ------
    ScenarioError
        If ``value`` is none of those, located at ``name``.

    Examples
    --------
    >>> node("sender", "leader", 3), node("sender", 2, 3), node("receiver", "*", 3)
    (3, 1, None)
    """
    if value == "*":
        return None
    if value == "leader":
        return n_followers
    if isinstance(value, bool) or not isinstance(value, int):
        raise ScenarioError(
            f'must be "leader", a follower number 1..{n_followers} or "*", '
            f"got {describe_value(value)}",
            name,
        )
    if not 1 <= value <= n_followers:
        raise ScenarioError(f"must be a follower number 1..{n_followers}, got {value}", name)
    return value - 1


def _endpoint(name: str, value: Any) -> Any:
    """Syntax of a sender/receiver (the range is checked against the formation later)."""
    if value in ("leader", "*"):
        return value
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ScenarioError(
            f'must be "leader", a follower number (1, 2, ...) or "*", got {describe_value(value)}',
            name,
        )
    return value


@dataclass(frozen=True, kw_only=True)
class NetworkOutage:
    """``[[network.outages]]``: the links ``sender -> receiver`` down in ``[start, end)``.

    Every message sent on those links in the window is lost.

    Parameters
    ----------
    sender, receiver : {"leader", "*"} or int, default "*"
        The links' ends: the leader, a follower number (1-based) or any node.
    start : float
        Start of the window [s], >= 0.
    end : float
        End of the window [s], > ``start``.

    Raises
    ------
    ScenarioError
        On a bad value, located at its key.
    """

    sender: Any = "*"
    receiver: Any = "*"
    start: float
    end: float

    def __post_init__(self) -> None:
        set_frozen(
            self,
            sender=_endpoint("sender", self.sender),
            receiver=_endpoint("receiver", self.receiver),
            start=check_positive("start", self.start, allow_zero=True),
            end=check_positive("end", self.end),
        )
        if self.end <= self.start:
            raise ScenarioError(f"must be after start ({self.start:g} s), got {self.end:g}", "end")

    def build(self, n_followers: int) -> Outage:
        """The :class:`sims.network.channels.Outage`, nodes resolved.

        Parameters
        ----------
        n_followers : int
            Number of followers ``N_F`` of the formation.

        Returns
        -------
        sims.network.channels.Outage

        Raises
        ------
        ScenarioError
            If a follower number is above ``n_followers``, located at its key.
        """
        return Outage(
            node("sender", self.sender, n_followers),
            node("receiver", self.receiver, n_followers),
            self.start,
            self.end,
        )


@dataclass(frozen=True, kw_only=True)
class NetworkLink:
    """``[[network.links]]``: loss, delay, jitter of the links ``sender -> receiver``.

    Each value replaces the ``[network]`` one on these links; at least one is set.

    Parameters
    ----------
    sender, receiver : {"leader", "*"} or int, default "*"
        The links' ends: the leader, a follower number (1-based) or any node.
    loss : float, optional
        Probability in [0, 1] that a message is lost.
    delay : float, optional
        Fixed latency [s], >= 0.
    jitter : float, optional
        Extra uniform latency in ``[0, jitter]`` [s], >= 0.

    Raises
    ------
    ScenarioError
        On a bad value, located at its key, or when none of the three is set.
    """

    sender: Any = "*"
    receiver: Any = "*"
    loss: float | None = None
    delay: float | None = None
    jitter: float | None = None

    def __post_init__(self) -> None:
        set_frozen(
            self,
            sender=_endpoint("sender", self.sender),
            receiver=_endpoint("receiver", self.receiver),
        )
        with located_at_keys(("loss", "delay", "jitter")):
            fault = LinkFault(None, None, self.loss, self.delay, self.jitter)
        set_frozen(self, loss=fault.loss, delay=fault.delay, jitter=fault.jitter)
        if self.loss is None and self.delay is None and self.jitter is None:
            raise ScenarioError("must set loss, delay or jitter (it changes nothing)")

    def build(self, n_followers: int) -> LinkFault:
        """The :class:`sims.network.channels.LinkFault`, nodes resolved.

        Parameters
        ----------
        n_followers : int
            Number of followers ``N_F`` of the formation.

        Returns
        -------
        sims.network.channels.LinkFault

        Raises
        ------
        ScenarioError
            If a follower number is above ``n_followers``, located at its key.
        """
        return LinkFault(
            node("sender", self.sender, n_followers),
            node("receiver", self.receiver, n_followers),
            self.loss,
            self.delay,
            self.jitter,
        )


@dataclass(frozen=True, kw_only=True)
class TopologySwitch:
    """``[[network.switches]]``: from ``at`` on, the graph is this one.

    Parameters
    ----------
    at : float
        Time [s] of the switch, >= 0; it takes effect at the first control
        step at or after it.
    kind : {"paper", "star"}, optional
        The graph switched to, by name, as in ``[topology]``.
    adjacency : array of arrays of 0/1, optional
        The graph switched to, as a matrix, as in ``[topology]``; one of
        ``kind`` and ``adjacency``.

    Raises
    ------
    ScenarioError
        On a bad value, located at its key, or when neither graph key is set.
    """

    at: float
    kind: str | None = None
    adjacency: tuple[tuple[int, ...], ...] | None = None
    _topology: TopologySection = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        set_frozen(self, at=check_positive("at", self.at, allow_zero=True))
        if self.kind is None and self.adjacency is None:
            raise ScenarioError("must set kind or adjacency (the graph switched to)")
        section = TopologySection(kind=self.kind, adjacency=self.adjacency)
        set_frozen(self, adjacency=section.adjacency, _topology=section)

    def build(self, n_followers: int) -> Topology:
        """The :class:`formctl.Topology` switched to.

        Parameters
        ----------
        n_followers : int
            Number of followers ``N_F`` of the formation.

        Returns
        -------
        formctl.Topology

        Raises
        ------
        ScenarioError
            If the graph does not fit ``n_followers`` followers.
        """
        return self._topology.build(n_followers)


@dataclass(frozen=True, kw_only=True)
class NetworkSection:
    """``[network]``: loss, latency, jitter, outages, switches; stale-message handling.

    Parameters
    ----------
    loss : float, default 0.0
        Probability in [0, 1] that a message is lost, every link.
    delay : float, default 0.0
        Fixed latency [s], >= 0, rounded up to whole control periods.
    jitter : float, default 0.0
        Extra uniform latency in ``[0, jitter]`` [s] per message, >= 0.
    burst_length : float, optional
        Losses in bursts of this mean length [messages], >= 1
        (Gilbert-Elliott); unset: independent.
    compensation : {"none", "shift"}, default "shift"
        What followers do with aged messages (:class:`formctl.stale.StaleMessages`).
    max_state_age : float, default 1.0
        A neighbour's state older than this [s] is dropped from the consensus
        (``"shift"``; :class:`formctl.stale.StaleMessages`).
    max_trajectory_age : float, default 10.0
        A trajectory older than this [s] brakes the follower to a hover
        (``"shift"``; :class:`formctl.stale.StaleMessages`).
    outages : sequence of NetworkOutage or of tables, default ()
        ``[[network.outages]]``.
    links : sequence of NetworkLink or of tables, default ()
        ``[[network.links]]``; the last entry that matches a link wins.
    switches : sequence of TopologySwitch or of tables, default ()
        ``[[network.switches]]``, in increasing ``at``.

    Raises
    ------
    ScenarioError
        On a bad value, located at its key.
    """

    loss: float = 0.0
    delay: float = 0.0
    jitter: float = 0.0
    burst_length: float | None = None
    compensation: str = _STALE["compensation"]
    max_state_age: float = _STALE["max_state_age"]
    max_trajectory_age: float = _STALE["max_trajectory_age"]
    outages: tuple[NetworkOutage, ...] = ()
    links: tuple[NetworkLink, ...] = ()
    switches: tuple[TopologySwitch, ...] = ()
    _stale: StaleMessages = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        with located_at_keys(("loss", "delay", "jitter")):
            LinkFault(None, None, self.loss, self.delay, self.jitter)
        set_frozen(
            self,
            loss=float(self.loss),
            delay=check_positive("delay", self.delay, allow_zero=True),
            jitter=check_positive("jitter", self.jitter, allow_zero=True),
            burst_length=check_optional_positive("burst_length", self.burst_length),
            compensation=check_choice("compensation", self.compensation, COMPENSATIONS),
        )
        if self.burst_length is not None and self.burst_length < 1.0:
            raise ScenarioError(f"must be >= 1 message, got {self.burst_length:g}", "burst_length")
        if self.burst_length is not None and self.loss > 0.0:
            most = self.burst_length / (self.burst_length + 1.0)
            if self.loss > most:
                raise ScenarioError(
                    f"must be at most {most:.3g} with bursts of mean length "
                    f"{self.burst_length:g} (burst_length / (burst_length + 1)), "
                    f"got {self.loss:g}",
                    "loss",
                )
        with located_at_keys(_STALE_KEYS):
            stale = StaleMessages(**{k: getattr(self, k) for k in _STALE_KEYS})
        set_frozen(
            self,
            max_state_age=stale.max_state_age,
            max_trajectory_age=stale.max_trajectory_age,
            outages=self._tables("outages", NetworkOutage),
            links=self._tables("links", NetworkLink),
            switches=self._tables("switches", TopologySwitch),
            _stale=stale,
        )
        times = [s.at for s in self.switches]
        if times != sorted(times) or len(set(times)) != len(times):
            raise ScenarioError(f"must be in increasing order of at, got {times}", "switches")

    def _tables(self, key: str, cls: type) -> tuple[Any, ...]:
        value = getattr(self, key)
        if not isinstance(value, (list, tuple)):
            raise ScenarioError(
                f"must be an array of tables ([[network.{key}]]), got {describe_value(value)}", key
            )
        out = []
        for i, table in enumerate(value):
            with located(f"{key}[{i}]"):
                out.append(build_from_table(cls, table))
        return tuple(out)

    @property
    def ideal(self) -> bool:
        """True when the network is the paper's: nothing lost, nothing late."""
        return (
            self.loss == 0.0
            and self.delay == 0.0
            and self.jitter == 0.0
            and not self.outages
            and not self.links
        )

    @property
    def stale(self) -> StaleMessages:
        """The followers' handling of aged and missing messages."""
        return self._stale

    def check(self, n_followers: int, dt: float) -> None:
        """Resolve every node and graph against the formation.

        Parameters
        ----------
        n_followers : int
            Number of followers ``N_F`` of the formation.
        dt : float
            Control period [s].

        Raises
        ------
        ScenarioError
            If a node or graph does not fit the formation, located at its entry.
        """
        for key in ("outages", "links", "switches"):
            for i, entry in enumerate(getattr(self, key)):
                with located(f"{key}[{i}]"):
                    entry.build(n_followers)
        self.channel(dt, n_followers, np.random.default_rng(0))

    def channel(self, dt: float, n_followers: int, rng: np.random.Generator) -> Channel:
        """The channel of the run.

        Parameters
        ----------
        dt : float
            Control period [s]; latencies are rounded up to whole periods.
        n_followers : int
            Number of followers ``N_F`` of the formation.
        rng : numpy.random.Generator
            Source of every loss and latency draw.

        Returns
        -------
        Channel
            An :class:`~sims.network.channels.IdealChannel` when the network
            is :attr:`ideal`, a :class:`~sims.network.channels.FaultChannel`
            otherwise.

        Raises
        ------
        ScenarioError
            On a setting the channel refuses, located at its key.
        """
        if self.ideal:
            return IdealChannel()
        with located_at_keys(("loss", "delay", "jitter", "burst_length")):
            return FaultChannel(
                dt,
                n_followers + 1,
                rng,
                loss=self.loss,
                delay=self.delay,
                jitter=self.jitter,
                burst_length=self.burst_length,
                outages=[o.build(n_followers) for o in self.outages],
                links=[link.build(n_followers) for link in self.links],
            )

    def switch_steps(self, dt: float) -> tuple[int, ...]:
        """The control step of each switch: the first at or after its ``at``.

        Parameters
        ----------
        dt : float
            Control period [s].

        Returns
        -------
        tuple of int
            One step index per entry of :attr:`switches`, in their order.
        """
        return tuple(max(0, math.ceil(s.at / dt - 1e-9)) for s in self.switches)
