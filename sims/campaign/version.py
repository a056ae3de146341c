"""The code version that, with a resolved scenario, identifies a run.

A run's result depends on the scenario and on the code that flies it.  The
code version is ``formctl.__version__`` plus a SHA-256 of the source of the
three packages (``formctl``, ``solvers``, ``sims``: every ``.py`` and
``.toml`` file, by relative path and content), so any change to the code,
committed or not, gives every run a new id: a campaign never mixes results of
two code versions.  A git commit would miss uncommitted edits and is absent
from an installed package; the hash sees both.  The price: editing even a
comment makes a rerun fly every run again.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
from pathlib import Path

__all__ = ["PACKAGES", "code_version"]

#: The packages whose source is the code version.
PACKAGES = ("formctl", "solvers", "sims")


def _package_dir(name: str) -> Path:
    spec = importlib.util.find_spec(name)
    if spec is None or spec.origin is None:  # pragma: no cover - the packages are ours
        raise ImportError(f"package {name!r} is not importable")
    return Path(spec.origin).parent


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """``"<formctl version>+<12 hex digits of the source hash>"``; computed once per process.

    Examples
    --------
    >>> v = code_version()
    >>> v.split("+")[0] == __import__("formctl").__version__, len(v.split("+")[1])
    (True, 12)
    """
    import formctl

    digest = hashlib.sha256()
    for name in PACKAGES:
        root = _package_dir(name)
        files = sorted(p for p in root.rglob("*") if p.suffix in (".py", ".toml"))
        for path in files:
            if "__pycache__" in path.parts:
                continue
            digest.update(f"{name}/{path.relative_to(root).as_posix()}\0".encode())
            digest.update(path.read_bytes())
            digest.update(b"\0")
    return f"{formctl.__version__}+{digest.hexdigest()[:12]}"
