"""The communication graph of eq. (15) and Fig. 1b: who receives from whom.

Nodes are numbered from zero: followers ``0 .. N_F - 1`` (the paper's
followers 1 .. N_F) and the leader ``N_F`` (the paper's node ``N_F + 1``).

References
----------
The paper, Section 2 (Fig. 1b), Section 4.1 (eq. 15).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from solvers.validation import as_array, as_positive_int, read_only

from .exceptions import TopologyError

__all__ = ["Topology"]


class Topology:
    """Directed communication graph of eq. (15).

    Parameters
    ----------
    adjacency : array_like, shape (N_F + 1, N_F + 1)
        ``adjacency[i, j] = a_ij = 1`` when node ``i`` receives data from node
        ``j``, else 0.  Booleans or the numbers 0 and 1.  Nodes ``0 .. N_F-1``
        are followers, node ``N_F`` is the leader.

    Raises
    ------
    TopologyError
        If ``adjacency`` is not square with at least two nodes, holds entries
        other than 0/1, has a self loop, gives the leader an incoming edge
        (the leader receives nothing, Section 2), or leaves a follower that no
        directed path ``leader -> ... -> follower`` reaches.
    TypeError, NonFiniteError
        If ``adjacency`` is not real numeric data, or not finite.

    Notes
    -----
    Only the communication *status* 0/1 of eq. (15) is accepted, no weights:
    the paper's ``a_ij`` is a status, and the strength of the law is set by
    the gains ``beta`` (:class:`ConsensusGains`), so weights would be a second,
    redundant knob.

    Examples
    --------
    >>> topo = Topology.paper()
    >>> topo.n_followers, topo.leader, topo.in_neighbours(0)
    (3, 3, (1, 2, 3))
    >>> topo.laplacian.tolist()
    [[3.0, -1.0, -1.0], [-1.0, 2.0, 0.0], [-1.0, 0.0, 2.0]]
    """

    def __init__(self, adjacency: ArrayLike) -> None:
        a = as_array("adjacency", adjacency)
        if a.ndim != 2 or a.shape[0] != a.shape[1] or a.shape[0] < 2:
            raise TopologyError(
                "adjacency must be a square matrix over >= 2 nodes (followers + leader), "
                f"got shape {a.shape}"
            )
        bad = np.argwhere((a != 0) & (a != 1))
        if bad.size:
            i, j = bad[0]
            raise TopologyError(
                "adjacency entries must be 0 or 1 (communication status of eq. (15)), "
                f"got {a[i, j]:g} at [{i}, {j}]"
            )
        loops = np.flatnonzero(np.diag(a))
        if loops.size:
            raise TopologyError(
                f"adjacency must have a zero diagonal (no self loops), got loops at nodes "
                f"{loops.tolist()}"
            )
        n_f = a.shape[0] - 1
        if a[n_f].any():
            raise TopologyError(
                f"adjacency row {n_f} (the leader) must be zero, the leader receives nothing, "
                f"got edges from nodes {np.flatnonzero(a[n_f]).tolist()}"
            )
        unreachable = _unreachable(a)
        if unreachable:
            raise TopologyError(
                f"followers {unreachable} are not reachable from the leader (node {n_f}) "
                "along directed edges j -> i (adjacency[i, j] = 1)"
            )
        self._a = read_only(a)
        self._n_f = n_f
        self._in = tuple(tuple(np.flatnonzero(row).tolist()) for row in a)
        self._laplacian = read_only(np.diag(a[:n_f].sum(axis=1)) - a[:n_f, :n_f])

    @classmethod
    def from_edges(cls, n_followers: int, edges: Iterable[tuple[int, int]]) -> Topology:
        """A topology from ``(receiver, sender)`` pairs, i.e. ``a[receiver, sender] = 1``.

        The leader is node ``n_followers``.  Duplicated pairs count once.

        Parameters
        ----------
        n_followers : int
            Followers, >= 1.
        edges : iterable of (int, int)
            ``(receiver, sender)`` node pairs.

        Returns
        -------
        Topology

        Raises
        ------
        TypeError
            If ``n_followers`` or a node index is not an integer.
        ValueError
            If ``n_followers < 1``, a pair does not have two entries, or an
            index is outside ``0 .. n_followers``.
        TopologyError
            As :class:`Topology`.

        Examples
        --------
        >>> Topology.from_edges(2, [(0, 2), (1, 0)]).in_neighbours(1)
        (0,)
        """
        n_f = as_positive_int("n_followers", n_followers)
        a = np.zeros((n_f + 1, n_f + 1))
        for edge in edges:
            if len(edge) != 2:
                raise ValueError(f"edges must be (receiver, sender) pairs, got {edge!r}")
            i, j = (_node_index(f"edge {tuple(edge)!r}", v, n_f) for v in edge)
            a[i, j] = 1.0
        return cls(a)

    @classmethod
    def paper(cls) -> Topology:
        """The network of Fig. 1b: three followers, each hearing the leader.

        Follower 1 (node 0) also hears followers 2 and 3 (nodes 1, 2), and
        followers 2 and 3 hear follower 1.
        """
        return cls.from_edges(3, [(0, 3), (1, 3), (2, 3), (0, 1), (0, 2), (1, 0), (2, 0)])

    @classmethod
    def star(cls, n_followers: int) -> Topology:
        """Every follower hears only the leader.

        Parameters
        ----------
        n_followers : int
            Followers, >= 1.

        Returns
        -------
        Topology
        """
        n_f = as_positive_int("n_followers", n_followers)
        return cls.from_edges(n_f, [(i, n_f) for i in range(n_f)])

    @property
    def adjacency(self) -> NDArray[np.float64]:
        """``a_ij`` of eq. (15), (N_F+1, N_F+1), read-only."""
        return self._a

    @property
    def n_followers(self) -> int:
        """Number of followers ``N_F``."""
        return self._n_f

    @property
    def leader(self) -> int:
        """Index of the leader, ``N_F``."""
        return self._n_f

    @property
    def laplacian(self) -> NDArray[np.float64]:
        """Grounded Laplacian ``D - A_ff``, (N_F, N_F), read-only.

        ``D`` holds each follower's in-degree *including* its edge from the
        leader and ``A_ff`` is the follower-follower block of the adjacency;
        it is the matrix of eq. (15) with the leader's error set to zero.
        """
        return self._laplacian

    def in_neighbours(self, i: int) -> tuple[int, ...]:
        """Nodes node ``i`` receives from (``a_ij = 1``), ascending; the leader's is empty.

        Parameters
        ----------
        i : int
            A node (a follower, or the leader).

        Returns
        -------
        tuple of int
        """
        return self._in[_node_index("i", i, self._n_f)]

    def known_nodes(self, i: int) -> tuple[int, ...]:
        """Follower ``i`` then its follower in-neighbours: the nodes whose states it knows.

        Parameters
        ----------
        i : int
            A follower.

        Returns
        -------
        tuple of int

        Raises
        ------
        ValueError
            If ``i`` is not a follower index ``0 .. N_F - 1``.
        """
        i = _node_index("i", i, self._n_f - 1)
        return (i, *(j for j in self._in[i] if j != self._n_f))

    def follower(self, name: str, value: int) -> int:
        """``value`` checked as a follower index ``0 .. N_F - 1`` of this graph.

        Parameters
        ----------
        name : str
            What the caller calls it (the error messages name it).
        value : int
            The index.

        Returns
        -------
        int

        Raises
        ------
        TypeError
            If ``value`` is not an integer.
        ValueError
            If it is not a follower of this graph.
        """
        return _node_index(name, value, self._n_f - 1)

    def followers(self, nodes: Sequence[int] | None, name: str = "nodes") -> tuple[int, ...]:
        """Distinct follower indices (all followers for ``None``), checked.

        Parameters
        ----------
        nodes : sequence of int, optional
            Follower indices, distinct; ``None`` for ``0 .. N_F - 1``.
        name : str, default "nodes"
            What the caller calls them (the error messages name it).

        Returns
        -------
        tuple of int

        Raises
        ------
        TypeError, ValueError
            If an entry is not a follower index, or they are not distinct.
        """
        if nodes is None:
            return tuple(range(self._n_f))
        out = tuple(_node_index(f"{name} entry", j, self._n_f - 1) for j in nodes)
        if not out or len(set(out)) != len(out):
            raise ValueError(f"{name} must be distinct follower indices, got {list(nodes)}")
        return out

    def __repr__(self) -> str:
        edges = [(i, j) for i, row in enumerate(self._in) for j in row]
        return f"Topology.from_edges({self._n_f}, {edges})"


def _node_index(name: str, value: object, largest: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an integer node index, got {type(value).__name__}")
    if not 0 <= value <= largest:
        raise ValueError(f"{name} must be a node index in 0..{largest}, got {value}")
    return int(value)


def _unreachable(a: NDArray[np.float64]) -> list[int]:
    """Followers without a directed path from the leader (information flows j -> i)."""
    n_f = a.shape[0] - 1
    reached = np.zeros(n_f + 1, dtype=bool)
    reached[n_f] = True
    while True:
        new = (a[:, reached].any(axis=1)) & ~reached
        if not new.any():
            return np.flatnonzero(~reached).tolist()
        reached |= new
