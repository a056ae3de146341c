"""Channels: the fate of each message on the network (lost, or delivered after some steps).

:class:`sims.network.Network` asks its channel, once per message
``(sender, receiver, step)``, after how many control steps the message is
delivered (``0``: in the same step) or whether it is lost (``None``).
:class:`IdealChannel` is the paper's network; :class:`LossyChannel` and
:class:`DelayChannel` are the two elementary faults; :class:`FaultChannel`
is the scenario's ``[network]``: loss (independent or in bursts), a fixed
latency and a random jitter, links down for time windows, and any of those
per link.

Node numbers are those of :class:`formctl.consensus.Topology`: followers
``0 .. N_F - 1``, leader ``N_F``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from solvers.validation import as_positive_int, as_positive_scalar

__all__ = [
    "Channel",
    "DelayChannel",
    "FaultChannel",
    "IdealChannel",
    "LinkFault",
    "LossyChannel",
    "Outage",
    "latency_steps",
]


# A Protocol's signature is typing's placeholder (*args, **kwargs): nothing to document.
@runtime_checkable
class Channel(Protocol):  # numpydoc ignore=PR01
    """Decides the fate of one message.

    ``delay(sender, receiver, step)`` returns the number of control steps
    after ``step`` at which the message sent at ``step`` is delivered (``0``:
    at once, readable in the same step) or ``None`` when it is lost.  It is
    called once per message, in a fixed order (trajectories to followers
    ``0 .. N_F - 1``; states by receiver then sender, ascending), so a channel
    drawing from a seeded generator is reproducible.
    """

    def delay(self, sender: int, receiver: int, step: int) -> int | None:
        """Steps until delivery, or ``None`` if the message is lost.

        Parameters
        ----------
        sender, receiver : int
            The link's ends, node numbers (followers ``0 .. N_F - 1``, leader ``N_F``).
        step : int
            Control step at which the message is sent.

        Returns
        -------
        int or None
            Control steps after ``step`` at which the message is delivered
            (``0``: in the same step), or ``None`` when it is lost.
        """
        ...


class IdealChannel:
    """Every message is delivered at once (the paper's assumption).

    Examples
    --------
    >>> IdealChannel().delay(3, 0, 7)
    0
    """

    def delay(self, sender: int, receiver: int, step: int) -> int:
        """Steps until delivery: always 0.

        Parameters
        ----------
        sender, receiver : int
            The link's ends, node numbers (followers ``0 .. N_F - 1``, leader ``N_F``).
        step : int
            Control step at which the message is sent.

        Returns
        -------
        int
            0: delivered in the same step.
        """
        return 0

    def __repr__(self) -> str:
        return "IdealChannel()"


class LossyChannel:
    """Each message is lost independently with probability ``p_loss``, else delivered at once.

    Parameters
    ----------
    p_loss : float
        Loss probability in ``[0, 1]``.
    rng : numpy.random.Generator
        Source of the draws (one ``rng.random()`` per message).

    Raises
    ------
    TypeError
        If ``rng`` is not a :class:`numpy.random.Generator` or ``p_loss`` not a number.
    ValueError
        If ``p_loss`` is outside ``[0, 1]``.

    Examples
    --------
    >>> import numpy as np
    >>> ch = LossyChannel(1.0, np.random.default_rng(0))
    >>> ch.delay(3, 0, 0) is None
    True
    """

    def __init__(self, p_loss: float, rng: np.random.Generator) -> None:
        p = as_positive_scalar("p_loss", p_loss, allow_zero=True)
        if p > 1.0:
            raise ValueError(f"p_loss must be a probability in [0, 1], got {p}")
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        self._p = p
        self._rng = rng

    @property
    def p_loss(self) -> float:
        """Loss probability."""
        return self._p

    def delay(self, sender: int, receiver: int, step: int) -> int | None:
        """``None`` with probability ``p_loss``, else 0.

        Parameters
        ----------
        sender, receiver : int
            The link's ends, node numbers (followers ``0 .. N_F - 1``, leader ``N_F``).
        step : int
            Control step at which the message is sent.

        Returns
        -------
        int or None
            ``None`` when the message is lost, else 0 (delivered in the same step).
        """
        return None if self._rng.random() < self._p else 0

    def __repr__(self) -> str:
        return f"LossyChannel(p_loss={self._p:g}, rng=...)"


class DelayChannel:
    """Every message arrives exactly ``steps`` control steps after it was sent.

    Parameters
    ----------
    steps : int
        Delay ``>= 0`` in control steps.

    Raises
    ------
    TypeError, ValueError
        If ``steps`` is not an integer ``>= 0``.

    Examples
    --------
    >>> DelayChannel(2).delay(3, 0, 7)
    2
    """

    def __init__(self, steps: int) -> None:
        self._steps = as_positive_int("steps", steps, minimum=0)

    @property
    def steps(self) -> int:
        """Delay in control steps."""
        return self._steps

    def delay(self, sender: int, receiver: int, step: int) -> int:
        """Steps until delivery: always :attr:`steps`.

        Parameters
        ----------
        sender, receiver : int
            The link's ends, node numbers (followers ``0 .. N_F - 1``, leader ``N_F``).
        step : int
            Control step at which the message is sent.

        Returns
        -------
        int
            :attr:`steps`.
        """
        return self._steps

    def __repr__(self) -> str:
        return f"DelayChannel({self._steps})"


def latency_steps(latency: float, dt: float) -> int:
    """A latency in control steps, rounded **up**.

    A message is read at the first step at or after its arrival; a 1e-9
    relative allowance absorbs round-off (0.3 s at 0.1 s is 3 steps, not 4).

    Parameters
    ----------
    latency : float
        Latency [s], >= 0.
    dt : float
        Control period [s], > 0.

    Returns
    -------
    int
        Steps, >= 0.

    Examples
    --------
    >>> latency_steps(0.3, 0.1), latency_steps(0.05, 0.1), latency_steps(0.0, 0.1)
    (3, 1, 0)
    """
    return max(0, math.ceil(latency / dt - 1e-9))


def _node(name: str, value: int | None, n_nodes: int) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be a node number or None (any), got {value!r}")
    if not 0 <= value < n_nodes:
        raise ValueError(f"{name} must be a node in 0..{n_nodes - 1} or None (any), got {value}")
    return int(value)


def _probability(name: str, value: float) -> float:
    p = as_positive_scalar(name, value, allow_zero=True)
    if p > 1.0:
        raise ValueError(f"{name} must be a probability in [0, 1], got {p}")
    return p


@dataclass(frozen=True)
class Outage:
    """Every message from ``sender`` to ``receiver`` sent in ``[start, end)`` is lost.

    Parameters
    ----------
    sender, receiver : int or None
        The links' ends, node numbers (followers ``0 .. N_F - 1``, leader
        ``N_F``), or ``None`` for any node.
    start : float
        Start of the window [s], >= 0.
    end : float
        End of the window [s], > ``start``.

    Raises
    ------
    TypeError, ValueError
        If a time is not a number in range.
    """

    sender: int | None
    receiver: int | None
    start: float
    end: float

    def __post_init__(self) -> None:
        start = as_positive_scalar("start", self.start, allow_zero=True)
        end = as_positive_scalar("end", self.end)
        if end <= start:
            raise ValueError(f"end must be after start ({start:g} s), got {end:g}")
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "end", end)

    def matches(self, sender: int, receiver: int) -> bool:
        """True when this outage concerns the link ``sender -> receiver``.

        Parameters
        ----------
        sender, receiver : int
            The link's ends, node numbers.

        Returns
        -------
        bool
        """
        return (self.sender is None or self.sender == sender) and (
            self.receiver is None or self.receiver == receiver
        )


@dataclass(frozen=True)
class LinkFault:
    """Loss, latency and jitter of the links ``sender -> receiver``.

    Unset values (``None``) keep those of the channel.

    Parameters
    ----------
    sender, receiver : int or None
        The links' ends, node numbers (followers ``0 .. N_F - 1``, leader
        ``N_F``), or ``None`` for any node.
    loss : float, optional
        Probability in ``[0, 1]`` that a message is lost.
    delay : float, optional
        Fixed latency [s], >= 0.
    jitter : float, optional
        Extra latency drawn uniformly in ``[0, jitter]`` [s], >= 0.

    Raises
    ------
    TypeError, ValueError
        If a value is not a number in range, naming it.
    """

    sender: int | None
    receiver: int | None
    loss: float | None = None
    delay: float | None = None
    jitter: float | None = None

    def __post_init__(self) -> None:
        if self.loss is not None:
            object.__setattr__(self, "loss", _probability("loss", self.loss))
        for name in ("delay", "jitter"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, as_positive_scalar(name, value, allow_zero=True))


class FaultChannel:
    """Loss, latency, jitter and outages, per link (the scenario's ``[network]``).

    Parameters
    ----------
    dt : float
        Control period [s]: latencies are rounded up to whole periods
        (:func:`latency_steps`).
    n_nodes : int
        Followers and the leader.
    rng : numpy.random.Generator
        Source of every draw (the scenario's, seeded by its ``seed``).
    loss : float, default 0.0
        Probability that a message is lost, in ``[0, 1]``.
    delay : float, default 0.0
        Fixed latency [s], >= 0.
    jitter : float, default 0.0
        Extra latency drawn uniformly in ``[0, jitter]`` [s] per message; the
        order of arrival is then not guaranteed (the network keeps the newest
        sent, so a late old message never replaces a newer one).
    burst_length : float, optional
        Mean length of a burst of losses [messages], >= 1: the loss of each
        link follows a Gilbert-Elliott chain whose bad state loses every
        message, with the stationary loss ``loss`` (needs ``loss <=
        burst_length / (burst_length + 1)``).  Unset: independent losses.
    outages : sequence of Outage
        Windows in which links are down (every message lost).
    links : sequence of LinkFault
        Per-link loss, delay and jitter; the last that matches a link wins.

    Notes
    -----
    The draws per message, in order: the loss (one uniform, or the chain's
    transition and nothing more: its bad state loses for certain), then the
    jitter (one uniform, only when the link has jitter and the message was
    not lost).  A message sent in an outage draws nothing.  The same seed
    and the same messages give the same fates.

    Examples
    --------
    >>> ch = FaultChannel(0.1, 4, np.random.default_rng(0), delay=0.3)
    >>> ch.delay(3, 0, 0)
    3
    >>> down = FaultChannel(0.1, 4, np.random.default_rng(0), outages=[Outage(3, None, 1.0, 2.0)])
    >>> down.delay(3, 0, 10) is None, down.delay(3, 0, 20)
    (True, 0)
    """

    def __init__(
        self,
        dt: float,
        n_nodes: int,
        rng: np.random.Generator,
        *,
        loss: float = 0.0,
        delay: float = 0.0,
        jitter: float = 0.0,
        burst_length: float | None = None,
        outages: Sequence[Outage] = (),
        links: Sequence[LinkFault] = (),
    ) -> None:
        self._dt = as_positive_scalar("dt", dt)
        self._n = as_positive_int("n_nodes", n_nodes, minimum=2)
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        self._rng = rng
        self._loss = _probability("loss", loss)
        self._delay = as_positive_scalar("delay", delay, allow_zero=True)
        self._jitter = as_positive_scalar("jitter", jitter, allow_zero=True)
        self._burst: float | None = None
        if burst_length is not None:
            self._burst = as_positive_scalar("burst_length", burst_length)
            if self._burst < 1.0:
                raise ValueError(f"burst_length must be >= 1 message, got {self._burst}")
        for o in outages:
            if not isinstance(o, Outage):
                raise TypeError(f"outages must hold Outage, got {type(o).__name__}")
            _node("outage sender", o.sender, self._n)
            _node("outage receiver", o.receiver, self._n)
        for link in links:
            if not isinstance(link, LinkFault):
                raise TypeError(f"links must hold LinkFault, got {type(link).__name__}")
            _node("link sender", link.sender, self._n)
            _node("link receiver", link.receiver, self._n)
        self._outages = tuple(outages)
        self._links = tuple(links)
        self._settings: dict[tuple[int, int], tuple[float, int, float, float, float, float]] = {}
        self._bad: dict[tuple[int, int], bool] = {}
        if self._burst is not None:
            for s in range(self._n):  # every link's loss must be reachable in bursts
                for r in range(self._n):
                    self._link(s, r)

    @property
    def outages(self) -> tuple[Outage, ...]:
        """The outage windows."""
        return self._outages

    def _link(self, sender: int, receiver: int) -> tuple[float, int, float, float, float, float]:
        """(loss, latency steps, latency [s], jitter [s], p good->bad, p bad->good), cached."""
        key = (sender, receiver)
        got = self._settings.get(key)
        if got is not None:
            return got
        loss, delay, jitter = self._loss, self._delay, self._jitter
        for link in self._links:
            if (link.sender is None or link.sender == sender) and (
                link.receiver is None or link.receiver == receiver
            ):
                loss = loss if link.loss is None else link.loss
                delay = delay if link.delay is None else link.delay
                jitter = jitter if link.jitter is None else link.jitter
        p_gb = p_bg = 0.0
        if self._burst is not None and loss > 0.0:
            p_bg = 1.0 / self._burst
            if loss >= 1.0 or loss * p_bg / (1.0 - loss) > 1.0:
                most = self._burst / (self._burst + 1.0)
                raise ValueError(
                    f"loss {loss:g} cannot come in bursts of mean length {self._burst:g}: "
                    f"at most {most:.3g} (burst_length / (burst_length + 1))"
                )
            p_gb = loss * p_bg / (1.0 - loss)
        got = (loss, latency_steps(delay, self._dt), delay, jitter, p_gb, p_bg)
        self._settings[key] = got
        return got

    def delay(self, sender: int, receiver: int, step: int) -> int | None:
        """Steps until delivery, or ``None`` if the message is lost.

        Parameters
        ----------
        sender, receiver : int
            The link's ends, node numbers (followers ``0 .. N_F - 1``, leader ``N_F``).
        step : int
            Control step at which the message is sent.

        Returns
        -------
        int or None
            Control steps after ``step`` at which the message is delivered
            (``0``: in the same step), or ``None`` when it is lost.
        """
        t = step * self._dt
        for o in self._outages:
            if o.start <= t + 1e-9 < o.end and o.matches(sender, receiver):
                return None
        loss, steps, delay, jitter, p_gb, p_bg = self._link(sender, receiver)
        if loss > 0.0:
            if self._burst is None:
                if self._rng.random() < loss:
                    return None
            else:
                key = (sender, receiver)
                was = self._bad.get(key)
                u = self._rng.random()
                # The first message of a link draws from the chain's stationary law.
                threshold = loss if was is None else (1.0 - p_bg if was else p_gb)
                bad = u < threshold
                self._bad[key] = bad
                if bad:
                    return None
        if jitter > 0.0:
            return latency_steps(delay + jitter * self._rng.random(), self._dt)
        return steps

    def __repr__(self) -> str:
        burst = "" if self._burst is None else f", burst_length={self._burst:g}"
        return (
            f"FaultChannel(loss={self._loss:g}, delay={self._delay:g}, jitter={self._jitter:g}"
            f"{burst}, outages={len(self._outages)}, links={len(self._links)})"
        )
