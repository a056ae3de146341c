"""What the followers hold at a control step: the leader's trajectories, their neighbours' states.

The network of Fig. 1b (Sections 2, 5.2) delivers two kinds of message: the
leader's desired formation trajectories (eqs. 30-36, Section 5.1.2), and the
followers' states to the followers that hear them.  :class:`Received` is what
a group of followers holds after a step's delivery, stacked for the batched
follower law (:class:`formctl.follower.FollowerFleet`): the distinct
trajectory messages, which one each follower holds and how old it is, every
link's newest state and its age.  :func:`links` gives the links' order.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .topology import Topology

__all__ = ["NO_MESSAGE", "Received", "links"]

Array = NDArray[np.float64]
Index = NDArray[np.int64]

#: :attr:`Received.trajectory` of a follower that holds no message yet.
NO_MESSAGE = -1


@dataclass(frozen=True)
class Received:
    """What ``F`` followers hold at one control step (the network's delivery).

    The leader's trajectory messages that some follower holds, and, per
    follower, which of them it holds and how old it is; the newest state of
    every *link* (receiver follower, sender follower) and its age.  The links
    are ordered follower by follower (in the fleet's row order), each
    follower's in the order of :meth:`Topology.known_nodes` after itself:
    :func:`links` lists them.

    Parameters
    ----------
    formation : numpy.ndarray, shape (T, F_all, N+1, 2)
        The ``T`` distinct trajectory messages held: each every follower's
        desired formation positions ``[x, y]`` [m] over the horizon (eqs.
        30-36), follower ``j`` in row ``j`` (node numbers).
    altitude : numpy.ndarray, shape (T, N+1)
        Their desired altitudes [m] (Section 5.1.2).
    sent : numpy.ndarray of int, shape (T,)
        Their send steps (the same for the same message from step to step).
    trajectory : numpy.ndarray of int, shape (F,)
        The message (index into the ``T``) each follower holds,
        :data:`NO_MESSAGE` (-1) for none yet.
    trajectory_age : numpy.ndarray of int, shape (F,)
        Control steps since it was sent (0: fresh); -1 for none.
    neighbour_states : numpy.ndarray, shape (E, 8)
        The newest normalised horizontal state (eq. 43) received on each link;
        NaN where none was.
    state_age : numpy.ndarray of int, shape (E,)
        Steps since each was sent; -1 for none.
    """

    formation: Array
    altitude: Array
    sent: Index
    trajectory: Index
    trajectory_age: Index
    neighbour_states: Array
    state_age: Index

    @property
    def current(self) -> bool:
        """True when every follower holds one message, just sent, and every link's state
        arrived this step (the paper's network): nothing to age, shift or predict."""
        known = self.__dict__.get("_current")  # worked out once (the fields are frozen)
        if known is None:
            known = (
                len(self.sent) == 1
                and not np.count_nonzero(self.trajectory_age)
                and not np.count_nonzero(self.state_age)
            )
            self.__dict__["_current"] = known
        return known

    @classmethod
    def fresh(
        cls,
        formation: ArrayLike,
        altitude: ArrayLike,
        published: ArrayLike,
        topology: Topology,
        rows: Sequence[int] | None = None,
        *,
        step: int = 0,
    ) -> Received:
        """What followers ``rows`` hold on the paper's network: everything just sent.

        Parameters
        ----------
        formation : array_like, shape (F_all, N+1, 2)
            The leader's desired formation positions of every follower [m].
        altitude : array_like, shape (N+1,)
            Its desired altitude [m].
        published : array_like, shape (F_all, 8)
            What every follower published this step (eq. 43 states).
        topology : Topology
            The active graph.
        rows : sequence of int, optional
            The receiving followers, in order (default all).
        step : int, default 0
            The send step.

        Returns
        -------
        Received
        """
        f = np.asarray(formation, dtype=float)
        rows_ = topology.followers(rows, "rows")
        _, senders = links(topology, rows_)
        n = len(rows_)
        return cls(
            formation=f[None],
            altitude=np.asarray(altitude, dtype=float)[None],
            sent=np.array([step]),
            trajectory=np.zeros(n, dtype=np.int64),
            trajectory_age=np.zeros(n, dtype=np.int64),
            neighbour_states=np.asarray(published, dtype=float)[senders],
            state_age=np.zeros(len(senders), dtype=np.int64),
        )


def links(topology: Topology, rows: Sequence[int]) -> tuple[Index, Index]:
    """The links of followers ``rows``: each link's receiver row and sender node, (E,) each.

    Follower by follower in the order of ``rows``, each follower's follower
    in-neighbours in the order of :meth:`Topology.known_nodes` (the order of
    :attr:`Received.neighbour_states`).

    Parameters
    ----------
    topology : Topology
        The graph.
    rows : sequence of int
        The receiving followers.

    Returns
    -------
    receiver : numpy.ndarray of int
        The row (position in ``rows``) of each link's receiver.
    sender : numpy.ndarray of int
        Each link's sending follower (node number).
    """
    receiver: list[int] = []
    sender: list[int] = []
    for r, i in enumerate(rows):
        nodes = topology.known_nodes(i)[1:]
        receiver += [r] * len(nodes)
        sender += nodes
    return np.array(receiver, dtype=np.int64), np.array(sender, dtype=np.int64)
