"""CasADi functions as native code: generated C, compiled once, cached on disk.

CasADi evaluates an ``SX`` function in its virtual machine, one instruction
at a time.  The plant's period function (10 RK4 substeps of the 6DOF EOM,
:mod:`sims.plants.plant`) costs about 18 us per vehicle there; compiled by the
system's C compiler it costs about 2.5 us, with the same result bit for bit
(no fast-math: the compiler keeps the operations and their order).  For a
formation of a hundred that is the difference between the plant taking half
of the loop and a tenth of it.

The C source is CasADi's own code generation (``casadi.CodeGenerator``), the
library is loaded with ``casadi.external``.  Each distinct function (its
source's SHA-256) is compiled once per machine and kept in the cache folder:
``$FORMCTL_CACHE``, else ``$XDG_CACHE_HOME/formctl``, else
``~/.cache/formctl``.  Without a working C compiler (``$CC``, ``cc``,
``gcc``) :func:`compiled` returns ``None`` and the caller keeps the virtual
machine: nothing is required beyond pip.
"""

from __future__ import annotations

import functools
import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import casadi

__all__ = ["cache_folder", "compiled", "compiler"]

logger = logging.getLogger(__name__)

#: Flags of the compilation: optimised, position independent, a shared library.
#: No -ffast-math and no -march: the machine code computes what the VM does.
CFLAGS = ("-O2", "-fPIC", "-shared")


@functools.cache
def compiler() -> str | None:
    """The C compiler used (``$CC``, ``cc`` or ``gcc`` on the path), or ``None``."""
    for name in (os.environ.get("CC"), "cc", "gcc"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def cache_folder() -> Path:
    """Where compiled functions are kept (see the module docstring).

    Returns
    -------
    pathlib.Path
        ``$FORMCTL_CACHE``, else ``$XDG_CACHE_HOME/formctl``, else
        ``~/.cache/formctl``.
    """
    if os.environ.get("FORMCTL_CACHE"):
        return Path(os.environ["FORMCTL_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "formctl"


def compiled(function: casadi.Function) -> casadi.Function | None:
    """``function`` compiled to native code, or ``None`` where that is not possible.

    Parameters
    ----------
    function : casadi.Function
        Any function CasADi can generate C code for (``SX`` graphs).

    Returns
    -------
    casadi.Function or None
        The same function (same name, inputs and outputs) evaluated by a
        compiled library; ``None`` without a C compiler or when compiling
        fails (logged at debug level), so the caller falls back on
        ``function`` itself.
    """
    import casadi as ca

    cc = compiler()
    if cc is None:
        logger.debug("no C compiler found: %s stays in CasADi's virtual machine", function.name())
        return None
    name = function.name()
    generator = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    generator.add(function)
    source = generator.dump()
    digest = hashlib.sha256((source + " ".join(CFLAGS)).encode()).hexdigest()[:20]
    try:
        library = _library(cc, name, source, digest)
        return ca.external(name, str(library))
    except (OSError, subprocess.CalledProcessError, RuntimeError) as exc:
        logger.debug("compiling %s failed (%s): it stays in CasADi's virtual machine", name, exc)
        return None


def _library(cc: str, name: str, source: str, digest: str) -> Path:
    """The cached shared library of ``source``, compiled first if it is not there."""
    folder = cache_folder()
    target = folder / f"{name}-{digest}.so"
    if target.exists():
        return target
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=folder) as tmp:
        c_file = Path(tmp) / f"{name}.c"
        c_file.write_text(source)
        built = Path(tmp) / f"{name}.so"
        subprocess.run(
            [cc, *CFLAGS, str(c_file), "-o", str(built), "-lm"],
            check=True,
            capture_output=True,
            timeout=120,
        )
        # Atomic: a concurrent process (a campaign's workers) finds a whole file or none.
        os.replace(built, target)
    return target
