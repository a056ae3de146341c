"""Keep a native solver's printing off the screen, at the level it prints at.

Solvers print in two places: through Python's ``sys.stdout``/``sys.stderr``
(OSQP 1.x's "Polishing not needed ...", whatever ``verbose`` says; CasADi's
plugins, whose text CasADi routes through :mod:`sys`) and, from C, straight
to file descriptors 1 and 2 (CasADi's OSQP plugin, PIQP's note on unbounded
rows).  :class:`Quiet` handles both, for every backend: Python-level text
is collected (and kept for the caller to look at) or discarded, and the
given descriptors point at the null device for the duration.
"""

from __future__ import annotations

import functools
import io
import os
import sys
from types import TracebackType
from typing import Any, Literal

__all__ = ["Quiet", "Stream"]

#: A Python-level stream :class:`Quiet` can redirect.
Stream = Literal["stdout", "stderr"]


class _Discard(io.TextIOBase):
    """A text sink that keeps nothing (cheaper than opening the null device)."""

    def write(self, text: str) -> int:
        return len(text)


_DISCARD = _Discard()


@functools.cache
def _devnull() -> int:
    """One write descriptor on the null device for the whole process."""
    return os.open(os.devnull, os.O_WRONLY)


class Quiet:
    """Context manager that silences a solver for the duration of a call.

    Parameters
    ----------
    active : bool, default True
        False: change nothing (one ``with`` statement serves a call site
        whether or not the user asked to see the solver's output).
    streams : tuple of {"stdout", "stderr"}, default ("stdout",)
        Python-level streams to redirect (``sys.stdout``, ``sys.stderr``).
    keep : bool, default False
        Collect the redirected text in :attr:`output` instead of discarding it.
    fds : tuple of int, default ()
        File descriptors (1 = stdout, 2 = stderr) that a C library writes to
        below Python's streams; pointed at the null device with two ``dup2``
        per descriptor (a few microseconds).  Output of other threads to them
        during the call is lost too.

    Notes
    -----
    Redirecting a process-wide stream is not thread-safe; neither is a
    solver that prints.  One instance serves one ``with`` block at a time.

    Examples
    --------
    >>> with Quiet(keep=True) as quiet:
    ...     print("iteration 1")
    >>> quiet.output
    'iteration 1\\n'
    >>> with Quiet():
    ...     print("lost")
    """

    __slots__ = (
        "_buffer",
        "_fds",
        "_plain",
        "_saved_fds",
        "_saved_streams",
        "active",
        "keep",
        "streams",
    )

    def __init__(
        self,
        active: bool = True,
        *,
        streams: tuple[Stream, ...] = ("stdout",),
        keep: bool = False,
        fds: tuple[int, ...] = (),
    ) -> None:
        self.active = active
        self.streams = streams
        self.keep = keep
        self._fds = fds
        self._buffer: io.StringIO | None = None
        self._saved_streams: list[Any] = []
        self._saved_fds: list[int] = []
        # The common case (a per-step solve): only sys.stdout, discarded; its
        # with block swaps one attribute (~0.8 us a block on a held instance).
        self._plain = active and streams == ("stdout",) and not keep and not fds

    @property
    def output(self) -> str:
        """Text the solver wrote through Python's streams ('' unless ``keep``)."""
        return "" if self._buffer is None else self._buffer.getvalue()

    def __enter__(self) -> Quiet:
        if self._plain:
            self._saved_streams.append(sys.stdout)
            sys.stdout = _DISCARD
            return self
        if not self.active:
            return self
        if self._fds:
            # Text Python has buffered belongs before the silence, not in it.
            sys.stdout.flush()
            sys.stderr.flush()
            self._saved_fds = [os.dup(fd) for fd in self._fds]
            for fd in self._fds:
                os.dup2(_devnull(), fd)
        sink: io.TextIOBase = _DISCARD
        if self.keep:
            self._buffer = io.StringIO()
            sink = self._buffer
        self._saved_streams = [getattr(sys, name) for name in self.streams]
        for name in self.streams:
            setattr(sys, name, sink)
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self._plain:
            sys.stdout = self._saved_streams.pop()
            return
        if not self.active:
            return
        for name, stream in zip(self.streams, self._saved_streams, strict=True):
            setattr(sys, name, stream)
        self._saved_streams = []
        for fd, copy in zip(self._fds, self._saved_fds, strict=True):
            os.dup2(copy, fd)
            os.close(copy)
        self._saved_fds = []
