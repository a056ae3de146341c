"""Output folders that never lose a run: checked first, written aside, renamed into place.

A run's files go to a folder that is decided and checked **before** the run
(:class:`OutputFolder`): a path that is a file, cannot be created or written,
or is too long is refused at once (:class:`OutputFolderError`), and so is an
existing non-empty folder unless ``overwrite`` is given.  The files are
written into a temporary sibling (``.<name>.partial-<random>``) and the
sibling is renamed into place only when everything was written
(:meth:`OutputFolder.commit`): an interrupted or failed write removes the
sibling and leaves the previous folder as it was.  With ``overwrite`` the
previous folder is replaced whole: renamed aside (``.<name>.old-<random>``),
the new one renamed in, the old one deleted.

The default folder of a scenario is :func:`default_folder`: its name made
safe (:func:`safe_name`) under ``runs/``.

Examples
--------
>>> safe_name("../../etc/passwd")
'etc_passwd'
>>> safe_name("My run: 3 followers")
'My_run_3_followers'
>>> str(default_folder("/abs/name"))
'runs/abs_name'
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import signal
import tempfile
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from types import TracebackType
from typing import Any

from solvers.exceptions import FormctlError

__all__ = [
    "MAX_NAME_LENGTH",
    "RUN_MARKERS",
    "OutputFolder",
    "OutputFolderError",
    "default_folder",
    "ensure_folder",
    "safe_name",
]

#: Longest default folder name made from a scenario name [characters].
MAX_NAME_LENGTH = 80
#: Files whose presence makes a folder a run folder that ``overwrite`` may replace.
RUN_MARKERS = frozenset({"metrics.json", "summary.md", "report.md", "run.log"})
#: Characters the temporary sibling adds to the folder's name.
_SIBLING_EXTRA = len(".partial-") + 1 + 12


class OutputFolderError(FormctlError, ValueError):
    """An output folder that cannot receive a run; the message says why."""


def safe_name(name: str, max_length: int = MAX_NAME_LENGTH) -> str:
    """``name`` as one folder name: no separators, no ``..``, bounded length.

    Every run of characters other than letters, digits, ``.``, ``_`` and
    ``-`` becomes one ``_``; leading dots and underscores go (no hidden or
    parent folders); a name longer than ``max_length`` is cut and given a
    hash of the whole name, so that two long names stay apart.  An empty
    result is ``"run"``.

    Parameters
    ----------
    name : str
        Any text.
    max_length : int, default :data:`MAX_NAME_LENGTH`
        Longest result, in characters.

    Returns
    -------
    str

    Raises
    ------
    TypeError
        If ``name`` is not a string.
    """
    if not isinstance(name, str):
        raise TypeError(f"name must be a string, got {type(name).__name__}")
    text = re.sub(r"[^A-Za-z0-9._-]+", "_", name)
    text = re.sub(r"\.{2,}", "_", text)
    text = re.sub(r"_{2,}", "_", text).strip("._-") or "run"
    if len(text) > max_length:
        digest = hashlib.sha1(name.encode("utf-8", "surrogatepass")).hexdigest()[:8]
        text = f"{text[: max_length - 9].rstrip('._-')}-{digest}"
    return text


def default_folder(name: str, root: str | Path = "runs") -> Path:
    """The default output folder of a run called ``name``: ``root/<safe name>``.

    Parameters
    ----------
    name : str
        The run's name (its scenario's).
    root : str or pathlib.Path, default "runs"
        The folder the runs' folders are in.

    Returns
    -------
    pathlib.Path
        ``root / safe_name(name)``.
    """
    return Path(root) / safe_name(name)


def ensure_folder(out_dir: Any) -> Path:
    """``out_dir`` as a folder that exists: created with its parents if missing.

    For writers that put files into a folder they are given (a run's
    figures and outputs, a comparison's report); the folder of a command,
    decided before anything runs, is an :class:`OutputFolder`.

    Parameters
    ----------
    out_dir : str or pathlib.Path

    Returns
    -------
    pathlib.Path

    Raises
    ------
    TypeError
        If ``out_dir`` is not a ``str`` or :class:`~pathlib.Path`.
    NotADirectoryError
        If ``out_dir`` exists and is not a folder.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     ensure_folder(Path(tmp) / "a" / "b").is_dir()
    True
    """
    if not isinstance(out_dir, (str, Path)):
        raise TypeError(f"out_dir must be a str or pathlib.Path, got {type(out_dir).__name__}")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"out_dir must be a folder, got the file {str(out)!r}")
    out.mkdir(parents=True, exist_ok=True)
    return out


def _check_length(path: Path) -> None:
    parent = next((p for p in path.parents if p.exists()), Path("."))
    try:
        name_max = os.pathconf(parent, "PC_NAME_MAX")
        path_max = os.pathconf(parent, "PC_PATH_MAX")
    except (OSError, ValueError, AttributeError):  # pragma: no cover - not POSIX
        name_max, path_max = 255, 4096
    for part in path.parts:
        if len(part.encode()) + _SIBLING_EXTRA > name_max:
            raise OutputFolderError(
                f"output folder name {part[:40]!r}... is {len(part)} characters long; "
                f"at most {name_max - _SIBLING_EXTRA} fit on this file system"
            )
    if len(str(path.resolve()).encode()) + _SIBLING_EXTRA > path_max:
        raise OutputFolderError(
            f"output folder path is {len(str(path.resolve()))} characters long; "
            f"at most {path_max - _SIBLING_EXTRA} fit on this file system"
        )


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextmanager
def _sigint_deferred() -> Iterator[None]:
    """SIGINT blocked for the block (main thread, POSIX); delivered right after."""
    mask = getattr(signal, "pthread_sigmask", None)
    if mask is None or threading.current_thread() is not threading.main_thread():
        yield
        return
    mask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        mask(signal.SIG_UNBLOCK, {signal.SIGINT})


class OutputFolder:
    """A run's output folder, checked now, filled aside and renamed into place.

    Parameters
    ----------
    path : str or Path
        Where the run's files must end up.
    overwrite : bool, default False
        Replace an existing non-empty folder whole (otherwise refused).

    Raises
    ------
    OutputFolderError
        At construction, before anything runs: ``path`` is a file, lies under
        a file, is too long, holds a previous run (without ``overwrite``), or
        its parent cannot be created or written (the message has the reason).
        ``overwrite`` replaces only a folder that holds a run (one of
        :data:`RUN_MARKERS`) and never one holding the current directory.

    Attributes
    ----------
    path : Path
        The final folder.
    staging : Path
        The temporary sibling the files are written into; exists from
        construction until :meth:`commit` or :meth:`discard`.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> root = pathlib.Path(tempfile.mkdtemp())
    >>> with OutputFolder(root / "run") as out:
    ...     _ = (out.staging / "metrics.json").write_text("{}")
    ...     _ = out.commit()
    >>> sorted(p.name for p in (root / "run").iterdir())
    ['metrics.json']
    >>> OutputFolder(root / "run")
    Traceback (most recent call last):
    ...
    sims.output.outdir.OutputFolderError: output folder ... holds a previous run (1 entry); ...
    """

    def __init__(self, path: str | Path, *, overwrite: bool = False) -> None:
        if not isinstance(path, (str, Path)):
            raise TypeError(f"path must be a str or Path, got {type(path).__name__}")
        if not isinstance(overwrite, bool):
            raise TypeError(f"overwrite must be a bool, got {type(overwrite).__name__}")
        if not str(path).strip():
            raise OutputFolderError("output folder must be a non-empty path")
        self.path = Path(path)
        shown = str(path)
        self.overwrite = overwrite
        self.committed = False
        self._abs = Path(os.path.abspath(self.path))
        _check_length(self._abs)
        if self.path.exists() and Path.cwd().resolve().is_relative_to(self.path.resolve()):
            raise OutputFolderError(
                f"output folder {shown!r} holds the current directory; choose another folder"
            )
        if self.path.exists() or self.path.is_symlink():
            if not self.path.is_dir() or self.path.is_symlink():
                raise OutputFolderError(
                    f"output folder {shown!r} exists and is not a folder"
                    f"{' (a symbolic link)' if self.path.is_symlink() else ''}"
                )
            entries = sorted(p.name for p in self.path.iterdir())
            if entries and not (set(entries) & RUN_MARKERS):
                raise OutputFolderError(
                    f"output folder {shown!r} is not empty and holds no run (no "
                    f"{', '.join(sorted(RUN_MARKERS))}); choose another folder"
                )
            if entries and not overwrite:
                raise OutputFolderError(
                    f"output folder {shown!r} holds a previous run ({len(entries)} "
                    f"entr{'y' if len(entries) == 1 else 'ies'}); pass --overwrite to "
                    "replace it whole, or choose another folder"
                )
        parent = self._abs.parent
        try:
            parent.mkdir(parents=True, exist_ok=True)
            self.staging = Path(tempfile.mkdtemp(prefix=f".{self._abs.name}.partial-", dir=parent))
            os.chmod(self.staging, 0o777 & ~_umask())  # mkdtemp's 0o700 is for secrets
        except OSError as exc:
            raise OutputFolderError(
                f"cannot write the output folder {str(self.path)!r}: "
                f"{exc.strerror or exc} ({exc.filename or parent})"
            ) from None

    def commit(self) -> Path:
        """Move the written files into place (replacing a previous folder whole).

        Two renames (the old folder aside, the new one in) with Ctrl-C held
        back between them, so that an interrupt leaves either the old run or
        the new one in place, never neither.

        Returns
        -------
        pathlib.Path
            The folder, now holding the run's files.
        """
        if self.committed:
            return self.path
        old = None
        with _sigint_deferred():
            if self.path.exists():
                if any(self.path.iterdir()):
                    parent = self._abs.parent
                    old = Path(tempfile.mkdtemp(prefix=f".{self._abs.name}.old-", dir=parent))
                    os.replace(self.path, old / "run")
                else:
                    self.path.rmdir()
            os.replace(self.staging, self.path)
            self.committed = True
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        return self.path

    def discard(self) -> None:
        """Remove the temporary sibling and what was written into it."""
        if not self.committed:
            shutil.rmtree(self.staging, ignore_errors=True)

    def __enter__(self) -> OutputFolder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.discard()  # nothing committed (an error, an interrupt): nothing is left

    def __repr__(self) -> str:
        state = "committed" if self.committed else "staging"
        return f"OutputFolder({str(self.path)!r}, {state})"
