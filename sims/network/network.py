"""The communication layer of Fig. 1b: what each follower receives, and when.

Every control step ``k`` two kinds of message cross the network (Sections 2
and 5.2):

* **trajectories**, from the leader to every follower: the desired formation
  positions over the horizon of the follower itself and of its follower
  in-neighbours (the "first data set" of Section 5.2), and the desired
  altitude trajectory, the same for all followers (Section 5.1.2);
* **states**, from follower ``j`` to follower ``i`` whenever ``i`` receives
  from ``j`` (``adjacency[i, j] = 1``): ``j``'s normalised horizontal state of
  eq. (43) and, optionally, its altitude (the "second data set").

The leader receives nothing (Section 2).  A :class:`Channel` decides per
message ``(sender, receiver, step)`` whether it arrives and after how many
steps; a receiver holds the newest message it got from each sender, so a lost
or late message leaves the previous one in place and its age grows.  Node
numbers are those of :class:`formctl.topology.Topology`: followers ``0 ..
N_F - 1`` (the paper's followers 1 .. N_F), leader ``N_F``.

A control step reads::

    net.publish_states(k, followers_xh)  # (N_F, 8), eq. (43)
    net.send_trajectories(k, horizontal, vertical)  # (N_F, N+1, 2), (N+1,)
    received = net.received()  # what every follower holds at k, for FollowerFleet.step
    inbox = net.inbox(i)  # the same for follower i alone, per node

:meth:`Network.received` is what the closed loop uses (:mod:`sims.runner`):
one :class:`formctl.messages.Received` for the batched follower law
:meth:`formctl.follower.FollowerFleet.step`; :meth:`Network.inbox` is one
follower's view of the same messages.
"""

from __future__ import annotations

import heapq
import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np

from formctl.consensus import Topology
from formctl.exceptions import DimensionError, TopologyError
from formctl.messages import NO_MESSAGE, Received
from solvers.validation import as_array, as_positive_int, read_only

from .channels import Channel, DelayChannel, FaultChannel, IdealChannel, LossyChannel

__all__ = [
    "Channel",
    "DelayChannel",
    "FaultChannel",
    "IdealChannel",
    "Inbox",
    "LossyChannel",
    "Network",
]

#: Length of the normalised horizontal state of eq. (43).
_N_HORIZONTAL = 8
_TRAJECTORY = 0
_STATE = 1


# --------------------------------------------------------------------------- inbox
@dataclass(frozen=True, eq=False)
class Inbox:
    """What one follower holds after the messages of a step were delivered.

    Built by :meth:`Network.inbox`; the arrays are read-only.

    Parameters
    ----------
    follower : int
        Receiving follower ``i``.
    step : int
        The network's current step (the latest step published or sent).
    nodes : tuple of int
        ``topology.known_nodes(i)``: ``i`` first, then its follower
        in-neighbours, the order of every per-node array here and of
        :class:`formctl.rollout.ConsensusRollout`'s stacked arguments.
    horizontal : numpy.ndarray or None
        ``(len(nodes), N+1, 2)`` desired formation positions ``[x, y]`` [m] of
        ``nodes`` over the horizon (Section 5.1.1), read-only; ``None`` until
        the first trajectory message arrives.
    vertical : numpy.ndarray or None
        ``(N+1,)`` desired altitude ``h`` [m] over the horizon (Section
        5.1.2), read-only; ``None`` like ``horizontal``.
    trajectory_step : int or None
        Step at which the held trajectories were sent.
    neighbour_states : numpy.ndarray
        ``(len(nodes) - 1, 8)`` normalised horizontal states (eq. 43) of
        ``nodes[1:]``, read-only; a row of NaN where nothing was received yet.
    neighbour_altitudes : numpy.ndarray
        ``(len(nodes) - 1,)`` altitudes [m] of ``nodes[1:]``, NaN where not
        received or not published.
    state_steps : tuple of (int or None)
        Step at which each held neighbour state was sent, ``None`` if none.
    """

    follower: int
    step: int
    nodes: tuple[int, ...]
    horizontal: np.ndarray | None
    vertical: np.ndarray | None
    trajectory_step: int | None
    neighbour_states: np.ndarray
    neighbour_altitudes: np.ndarray
    state_steps: tuple[int | None, ...]

    @property
    def trajectory_age(self) -> int | None:
        """``step - trajectory_step`` (0 when fresh), ``None`` if nothing received."""
        return None if self.trajectory_step is None else self.step - self.trajectory_step

    @property
    def state_ages(self) -> tuple[int | None, ...]:
        """``step - state_steps[k]`` per neighbour, ``None`` where nothing received."""
        return tuple(None if s is None else self.step - s for s in self.state_steps)

    @property
    def complete(self) -> bool:
        """True when the trajectories and every neighbour's state have been received."""
        return self.trajectory_step is not None and None not in self.state_steps

    def known_states(self, own: Any) -> np.ndarray:
        """``own`` stacked on :attr:`neighbour_states`: (len(nodes), 8) in :attr:`nodes` order.

        Parameters
        ----------
        own : array_like, shape (8,)
            The follower's own normalised horizontal state (its own sensors,
            not the network).

        Returns
        -------
        numpy.ndarray, shape (len(nodes), 8)
            A new array: ``own`` in row 0, then the neighbours' held states
            (NaN rows where none was received).

        Raises
        ------
        DimensionError, NonFiniteError, TypeError
            If ``own`` is not a finite real array of shape (8,).
        """
        x = as_array("own", own, shape=(_N_HORIZONTAL,))
        return np.vstack([x, self.neighbour_states])


# --------------------------------------------------------------------------- network
class Network:
    """Carries the leader's trajectories and the followers' states over a :class:`Topology`.

    Parameters
    ----------
    topology : formctl.topology.Topology
        Who receives from whom.  Every follower must receive from the leader:
        the desired formation trajectories come only from the leader (Section 2).
    channel : Channel, optional
        Fate of each message; default :class:`IdealChannel`.

    Raises
    ------
    TypeError
        If ``topology`` is not a Topology or ``channel`` has no ``delay`` method.
    TopologyError
        If a follower does not receive from the leader.

    Notes
    -----
    Messages hold references to one read-only copy of what was published at
    a step, so a step costs two small copies whatever the number of links.
    A receiver keeps, per sender, the message sent last among those it got
    (a late message never replaces a newer one).

    Examples
    --------
    >>> import numpy as np
    >>> net = Network(Topology.paper())
    >>> net.publish_states(0, np.arange(24.0).reshape(3, 8))
    >>> net.send_trajectories(0, np.zeros((3, 11, 2)), np.full(11, 5.0))
    >>> box = net.inbox(1)
    >>> box.nodes, box.horizontal.shape, box.neighbour_states[:, 0].tolist()
    ((1, 0), (2, 11, 2), [0.0])
    >>> box.trajectory_age, box.state_ages
    (0, (0,))
    """

    def __init__(self, topology: Topology, channel: Channel | None = None) -> None:
        if not isinstance(topology, Topology):
            raise TypeError(f"topology must be a Topology, got {type(topology).__name__}")
        if channel is None:
            channel = IdealChannel()
        if not isinstance(channel, Channel):
            raise TypeError(
                "channel must have a method delay(sender, receiver, step) -> int | None, "
                f"got {type(channel).__name__}"
            )
        n_f = topology.n_followers
        _check_hears_leader(topology)
        self._channel = channel
        self._ideal = type(channel) is IdealChannel
        self._n_f = n_f
        self._step = -1
        self._samples = 0  # of the trajectories, known from the first one sent
        # Held messages: (sent step, payload) per receiver.
        self._trajectories: list[tuple[int, tuple[np.ndarray, np.ndarray]] | None] = [None] * n_f
        self._links: list[list[tuple[int, tuple[np.ndarray, np.ndarray | None]] | None]] = []
        self._wire(topology)
        self._pending: list[tuple[int, int, int, int, int, int, Any]] = []
        self._sequence = 0
        self._sent = self._lost = self._delivered = self._late = self._dropped = 0

    def _wire(self, topology: Topology) -> None:
        """Who receives whose state; held states of links that remain are kept."""
        n_f = self._n_f
        old = {
            (i, j): self._links[i][k]
            for (i, j), k in getattr(self, "_slot", {}).items()
            if self._links and self._links[i][k] is not None
        }
        self._topology = topology
        self._nodes = tuple(topology.known_nodes(i) for i in range(n_f))
        self._node_index = tuple(np.array(nodes) for nodes in self._nodes)
        self._edges = tuple((i, j) for i in range(n_f) for j in self._nodes[i][1:])
        # Held states: per receiver, one (sent step, payload) slot per follower in-neighbour.
        self._slot = {(i, j): k for i in range(n_f) for k, j in enumerate(self._nodes[i][1:])}
        self._links = [[old.get((i, j)) for j in nodes[1:]] for i, nodes in enumerate(self._nodes)]
        self._neighbour_index = tuple(np.array(nodes[1:], dtype=int) for nodes in self._nodes)
        # Every link's sender, receiver by receiver (the order of Received's links).
        self._senders = np.array([j for nodes in self._nodes for j in nodes[1:]], dtype=np.int64)
        # The ages of a step on which everything is fresh, shared (read-only).
        self._zeros_f = read_only(np.zeros(n_f, dtype=np.int64))
        self._zeros_e = read_only(np.zeros(len(self._senders), dtype=np.int64))
        self._no_altitudes = tuple(np.full(len(nodes) - 1, np.nan) for nodes in self._nodes)
        for nan in self._no_altitudes:
            nan.setflags(write=False)

    def switch_topology(self, topology: Topology) -> None:
        """From now on, carry the followers' states over ``topology`` (same followers).

        States held on links that remain are kept; links that appear start
        empty (their neighbour is unknown until its first state arrives);
        messages in flight on links that disappeared are dropped on arrival
        (:attr:`messages_dropped`).  Held trajectories are kept; each follower
        then reads the rows of its new known nodes.

        Parameters
        ----------
        topology : formctl.topology.Topology
            The new graph, of the same followers; every follower must still
            receive from the leader.

        Raises
        ------
        TypeError, ValueError, TopologyError
            If ``topology`` is not a Topology of the same followers in which
            every follower hears the leader.
        """
        if not isinstance(topology, Topology):
            raise TypeError(f"topology must be a Topology, got {type(topology).__name__}")
        if topology.n_followers != self._n_f:
            raise ValueError(
                f"topology must have {self._n_f} followers, got {topology.n_followers}"
            )
        _check_hears_leader(topology)
        self._wire(topology)

    # ------------------------------------------------------------------ properties
    @property
    def topology(self) -> Topology:
        """The communication graph."""
        return self._topology

    @property
    def channel(self) -> Channel:
        """The channel deciding each message's fate."""
        return self._channel

    @property
    def step(self) -> int:
        """Latest step published or sent, -1 before the first."""
        return self._step

    @property
    def messages_sent(self) -> int:
        """Messages handed to the channel so far."""
        return self._sent

    @property
    def messages_lost(self) -> int:
        """Messages the channel dropped."""
        return self._lost

    @property
    def messages_delivered(self) -> int:
        """Messages delivered (the rest of the sent and not lost are in flight)."""
        return self._delivered

    @property
    def messages_late(self) -> int:
        """Messages delivered at least one control step after they were sent."""
        return self._late

    @property
    def messages_dropped(self) -> int:
        """Messages that arrived on a link a topology switch had removed."""
        return self._dropped

    # ------------------------------------------------------------------ sending
    def publish_states(self, step: int, states: Any, altitudes: Any = None) -> None:
        """Each follower sends its state to the followers that receive from it.

        Parameters
        ----------
        step : int
            Control step ``k >= 0``, not smaller than any step seen before.
        states : array_like, shape (N_F, 8)
            Normalised horizontal states of eq. (43), follower ``j`` in row ``j``.
            Carried as they are (non-finite values included: judging them is
            the plant's job, :meth:`sims.plants.plant.Plant.check`).
        altitudes : array_like, shape (N_F,), optional
            Altitudes ``h = -z`` [m].

        Raises
        ------
        TypeError, ValueError
            If ``step`` is not an integer ``>= 0`` or goes back in time.
        DimensionError, TypeError
            If ``states`` or ``altitudes`` has the wrong shape or is not numeric.
        """
        step = self._advance(step)
        s = _frozen_copy("states", states, (self._n_f, _N_HORIZONTAL))
        a = None if altitudes is None else _frozen_copy("altitudes", altitudes, (self._n_f,))
        payload = (s, a)
        if self._ideal:
            # Every link holds it at once (what _send and _deliver would do edge by
            # edge: sent, delivered, newest kept), as send_trajectories does.
            self._sent += len(self._edges)
            self._delivered += len(self._edges)
            held = (step, payload)
            for links in self._links:
                links[:] = [held] * len(links)
            return
        for receiver, sender in self._edges:
            self._send(_STATE, sender, receiver, step, payload)

    def send_trajectories(self, step: int, horizontal: Any, vertical: Any) -> None:
        """The leader sends every follower its trajectories and those of its neighbours.

        Parameters
        ----------
        step : int
            Control step ``k >= 0``, not smaller than any step seen before.
        horizontal : array_like, shape (N_F, N+1, 2)
            Desired formation positions ``[x, y]`` [m] of every follower over
            the horizon (Section 5.1.1, eqs. 30-36); follower ``i`` receives
            the rows of ``topology.known_nodes(i)``.
        vertical : array_like, shape (N+1,)
            Desired altitude trajectory [m] (Section 5.1.2), the same for all.

        Raises
        ------
        TypeError, ValueError
            If ``step`` is not an integer ``>= 0`` or goes back in time.
        DimensionError, TypeError
            If the arrays have the wrong shapes or are not numeric.
        """
        step = self._advance(step)
        h = _frozen_copy("horizontal", horizontal, None)
        if h.ndim != 3 or h.shape[0] != self._n_f or h.shape[2] != 2 or h.shape[1] < 1:
            raise DimensionError(
                f"horizontal must have shape ({self._n_f}, N+1, 2), got shape {h.shape}"
            )
        self._samples = h.shape[1]
        payload = (h, _frozen_copy("vertical", vertical, (h.shape[1],)))
        if self._ideal:
            # Every follower holds it at once (what _send and _deliver would do one
            # by one: sent, delivered, newest kept); a formation of hundreds sends a
            # message per follower every step.
            self._sent += self._n_f
            self._delivered += self._n_f
            self._trajectories = [(step, payload)] * self._n_f
            return
        leader = self._topology.leader
        for receiver in range(self._n_f):
            self._send(_TRAJECTORY, leader, receiver, step, payload)

    def _advance(self, step: Any) -> int:
        k = step if type(step) is int and step >= 0 else as_positive_int("step", step, minimum=0)
        if k < self._step:
            raise ValueError(f"step must not go back in time: got {k} after step {self._step}")
        self._step = k
        return k

    def _send(self, kind: int, sender: int, receiver: int, step: int, payload: Any) -> None:
        self._sent += 1
        if self._ideal:
            self._deliver(kind, sender, receiver, step, payload)
            return
        delay = self._channel.delay(sender, receiver, step)
        if delay is None:
            self._lost += 1
            return
        if isinstance(delay, bool) or not isinstance(delay, numbers.Integral) or delay < 0:
            raise ValueError(
                f"channel.delay({sender}, {receiver}, {step}) must return None or an "
                f"integer >= 0, got {delay!r}"
            )
        if delay == 0:
            self._deliver(kind, sender, receiver, step, payload)
        else:
            heapq.heappush(
                self._pending,
                (step + int(delay), self._sequence, kind, sender, receiver, step, payload),
            )
            self._sequence += 1

    def _deliver(self, kind: int, sender: int, receiver: int, sent: int, payload: Any) -> None:
        if kind == _STATE and (receiver, sender) not in self._slot:
            self._dropped += 1  # the link was switched off while the message was in flight
            return
        self._delivered += 1
        if sent < self._step:
            self._late += 1
        if kind == _TRAJECTORY:
            held = self._trajectories[receiver]
            if held is None or sent >= held[0]:
                self._trajectories[receiver] = (sent, payload)
        else:
            links = self._links[receiver]
            k = self._slot[receiver, sender]
            last = links[k]
            if last is None or sent >= last[0]:
                links[k] = (sent, payload)

    # ------------------------------------------------------------------ receiving
    def inbox(self, follower: int) -> Inbox:
        """What ``follower`` holds at the current step.

        Call it after the step's :meth:`publish_states` and
        :meth:`send_trajectories`: messages due at the current step are
        delivered first.

        Parameters
        ----------
        follower : int
            The receiving follower ``i``, ``0 .. N_F - 1``.

        Returns
        -------
        Inbox
            Its trajectories (rows of ``topology.known_nodes(i)``) and its
            neighbours' newest states, with the steps they were sent at.

        Raises
        ------
        TypeError, ValueError
            If ``follower`` is not an integer in ``0 .. N_F - 1``.
        """
        if type(follower) is not int and (
            isinstance(follower, bool) or not isinstance(follower, numbers.Integral)
        ):
            raise TypeError(f"follower must be an integer, got {type(follower).__name__}")
        if not 0 <= follower < self._n_f:
            raise ValueError(
                f"follower must be a follower index in 0..{self._n_f - 1}, got {follower}"
            )
        i = int(follower)
        self._deliver_due()

        nodes = self._nodes[i]
        held = self._trajectories[i]
        if held is None:
            horizontal = vertical = trajectory_step = None
        else:
            trajectory_step, (h_all, vertical) = held
            horizontal = h_all[self._node_index[i]]
            horizontal.setflags(write=False)
        states, altitudes, steps = self._neighbour_data(i)
        return Inbox(
            follower=i,
            step=self._step,
            nodes=nodes,
            horizontal=horizontal,
            vertical=vertical,
            trajectory_step=trajectory_step,
            neighbour_states=states,
            neighbour_altitudes=altitudes,
            state_steps=steps,
        )

    def received(self) -> Received:
        """What every follower holds at the current step, stacked for the followers' step.

        The batched form of :meth:`inbox` for followers ``0 .. N_F - 1``
        (:class:`formctl.messages.Received`): the distinct trajectory messages
        held, which one each follower holds and its age; every link's newest
        state and its age, the links follower by follower in the order of
        :meth:`Topology.known_nodes`.  Call it after the step's
        :meth:`publish_states` and :meth:`send_trajectories`: messages due at
        the current step are delivered first.

        Returns
        -------
        formctl.messages.Received
            For :meth:`formctl.follower.FollowerFleet.step`.  When every
            follower holds the same trajectory message (always so on an ideal
            channel), its arrays are read-only views of the sent ones, not
            copies.
        """
        self._deliver_due()
        step, n_f = self._step, self._n_f
        held = self._trajectories
        first = held[0] if held else None
        states, state_age = self._link_states()
        if first is not None and all(h is first for h in held):
            # Every follower holds one message (always so on an ideal channel): the
            # payload itself (read-only), no copies.
            sent, (h_all, vertical) = first
            return Received(
                formation=h_all[None],
                altitude=vertical[None],
                sent=np.array([sent]),
                trajectory=self._zeros_f,
                trajectory_age=self._zeros_f if sent == step else np.full(n_f, step - sent),
                neighbour_states=states,
                state_age=state_age,
            )
        seen: dict[int, int] = {}
        payloads: list[Any] = []
        which: list[int] = []
        for h in held:
            if h is None:
                which.append(NO_MESSAGE)
                continue
            k = seen.setdefault(id(h[1]), len(payloads))
            if k == len(payloads):
                payloads.append(h)
            which.append(k)
        index = np.array(which, dtype=np.int64)
        M = self._samples
        formation = np.empty((len(payloads), n_f, M, 2))
        altitude = np.empty((len(payloads), M))
        for k, (_, (h_all, vertical)) in enumerate(payloads):
            formation[k] = h_all
            altitude[k] = vertical
        sent_steps = np.array([p[0] for p in payloads], dtype=np.int64)
        ages = step - sent_steps[np.maximum(index, 0)] if len(sent_steps) else index
        return Received(
            formation=formation,
            altitude=altitude,
            sent=sent_steps,
            trajectory=index,
            trajectory_age=np.where(index >= 0, ages, -1),
            neighbour_states=states,
            state_age=state_age,
        )

    def _link_states(self) -> tuple[np.ndarray, np.ndarray]:
        """Every link's newest state (E, 8) (NaN: none) and its age (E,) (-1: none)."""
        flat = [link for links in self._links for link in links]
        first = flat[0] if flat else None
        if first is not None and all(link is first for link in flat):
            sent, (s_all, _) = first
            fresh = sent == self._step
            age_all = self._zeros_e if fresh else np.full(len(flat), self._step - sent)
            return s_all[self._senders], age_all
        states = np.full((len(flat), _N_HORIZONTAL), np.nan)
        age = np.full(len(flat), -1, dtype=np.int64)
        if not flat:
            return states, age
        groups: dict[int, tuple[int, np.ndarray, list[int]]] = {}
        for e, link in enumerate(flat):
            if link is not None:
                groups.setdefault(id(link[1]), (link[0], link[1][0], []))[2].append(e)
        for sent, s_all, rows in groups.values():
            states[rows] = s_all[self._senders[rows]]
            age[rows] = self._step - sent
        return states, age

    def _deliver_due(self) -> None:
        pending = self._pending
        while pending and pending[0][0] <= self._step:
            _, _, kind, sender, receiver, sent, payload = heapq.heappop(pending)
            self._deliver(kind, sender, receiver, sent, payload)

    def _neighbour_data(self, i: int) -> tuple[np.ndarray, np.ndarray, tuple[int | None, ...]]:
        links = self._links[i]
        index = self._neighbour_index[i]
        first = links[0] if links else None
        if first is not None and all(link is not None and link[1] is first[1] for link in links):
            # Every neighbour's newest state comes from one publication (always so on
            # an ideal channel): two gathers instead of a loop.
            sent, (s_all, a_all) = first
            states = s_all[index]
            altitudes = self._no_altitudes[i] if a_all is None else a_all[index]
            steps: tuple[int | None, ...] = (sent,) * len(index)
        else:
            states = np.full((len(index), _N_HORIZONTAL), np.nan)
            altitudes = np.full(len(index), np.nan)
            held: list[int | None] = []
            for k, (j, link) in enumerate(zip(index, links, strict=True)):
                if link is None:
                    held.append(None)
                    continue
                sent, (s_all, a_all) = link
                held.append(sent)
                states[k] = s_all[j]
                if a_all is not None:
                    altitudes[k] = a_all[j]
            steps = tuple(held)
        states.setflags(write=False)
        altitudes.setflags(write=False)
        return states, altitudes, steps

    def __repr__(self) -> str:
        return f"Network({self._topology!r}, channel={self._channel!r})"


def _check_hears_leader(topology: Topology) -> None:
    leader = topology.leader
    deaf = [i for i in range(topology.n_followers) if leader not in topology.in_neighbours(i)]
    if deaf:
        raise TopologyError(
            f"every follower must receive from the leader (node {leader}), which alone "
            f"sends the desired formation trajectories (Section 2); followers {deaf} do not"
        )


def _frozen_copy(name: str, value: Any, shape: tuple[int, ...] | None) -> np.ndarray:
    """A read-only float copy of ``value``, of exactly ``shape`` unless ``None``."""
    if type(value) is np.ndarray and value.dtype == np.float64:
        arr = value.copy()  # the per-step case: skip the generic conversion
    else:
        arr = np.array(as_array(name, value, finite=False), dtype=float, copy=True)
    if shape is not None and arr.shape != shape:
        raise DimensionError(f"{name} must have shape {shape}, got shape {arr.shape}")
    arr.setflags(write=False)
    return arr
