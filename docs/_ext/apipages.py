"""Write one API page per module of formctl, solvers and sims, from the modules' ``__all__``.

The pages are generated at every build (``builder-inited``) into ``docs/api/generated/``
(git-ignored), so an export added to or removed from an ``__all__`` is in the reference
at the next build without editing the docs.  Each object is documented once, on the page
of the module that defines it (its canonical name, e.g. ``formctl.mpc.CondensedMPC``);
a module that re-exports it (``formctl`` itself, ``formctl.exceptions``) links there.
Documenting under the canonical name is also what lets ``numpydoc_validation_exclude``
in ``conf.py`` name a module by its own path.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
import re
import types
from dataclasses import dataclass, field
from pathlib import Path

from sphinx.application import Sphinx
from sphinx.util import logging

logger = logging.getLogger(__name__)

OUT = Path("api") / "generated"


@dataclass
class Page:
    """What one module's page shows: its own objects by kind, and its re-exports."""

    module: types.ModuleType
    classes: list[str] = field(default_factory=list)
    exceptions: list[str] = field(default_factory=list)
    functions: list[str] = field(default_factory=list)
    data: list[str] = field(default_factory=list)
    reexports: list[tuple[str, str]] = field(default_factory=list)  # (name, canonical)
    submodules: list[str] = field(default_factory=list)


def _modules(package: str) -> list[types.ModuleType]:
    root = importlib.import_module(package)
    names = [package]
    if hasattr(root, "__path__"):
        names += [
            info.name
            for info in pkgutil.walk_packages(root.__path__, package + ".")
            if not info.name.endswith("__main__")  # importing it runs the command line
        ]
    return [importlib.import_module(name) for name in sorted(names)]


def _assigned(module: types.ModuleType) -> set[str]:
    """Names bound by a top-level assignment in the module's source (its own data)."""
    tree = ast.parse(Path(module.__file__ or "").read_text())
    names: set[str] = set()
    for node in tree.body:
        targets = node.targets if isinstance(node, ast.Assign) else []
        if isinstance(node, ast.AnnAssign):
            targets = [node.target]
        names.update(t.id for t in targets if isinstance(t, ast.Name))
    return names


def _page(module: types.ModuleType, all_modules: set[str]) -> Page:
    page = Page(module)
    prefix = module.__name__ + "."
    page.submodules = sorted(
        name for name in all_modules if name.startswith(prefix) and "." not in name[len(prefix) :]
    )
    own_data = _assigned(module)
    for name in getattr(module, "__all__", []):
        obj = getattr(module, name)
        if isinstance(obj, types.ModuleType):
            continue  # listed with the submodules
        home = getattr(obj, "__module__", None) or ""
        ours = home.partition(".")[0] in _PACKAGES
        if ours and (inspect.isclass(obj) or (callable(obj) and hasattr(obj, "__qualname__"))):
            if home != module.__name__:
                page.reexports.append((name, f"{home}.{obj.__qualname__}"))
            elif not inspect.isclass(obj):  # a function, also one wrapped in functools.cache
                page.functions.append(name)
            elif issubclass(obj, BaseException):
                page.exceptions.append(name)
            else:
                page.classes.append(name)
        elif name in own_data:
            page.data.append(name)
        else:
            page.reexports.append((name, _data_home(name, obj)))
    return page


def _data_home(name: str, obj: object) -> str:
    for module_name, module in list(_LOADED.items()):
        if getattr(module, name, None) is obj and name in _assigned(module):
            return f"{module_name}.{name}"
    raise RuntimeError(f"cannot tell which module defines {name!r}")


_LOADED: dict[str, types.ModuleType] = {}
_PACKAGES: set[str] = set()


def _heading(text: str, char: str) -> list[str]:
    return [text, char * len(text), ""]


def _render(page: Page) -> str:
    name = page.module.__name__
    lines = _heading(f"``{name}``", "=")
    lines += [f".. automodule:: {name}", ""]
    own = page.classes + page.exceptions + page.functions + page.data
    if own:
        lines += [".. rubric:: Summary", "", ".. autosummary::", "   :nosignatures:", ""]
        # Relative names: automodule has made this module the current one.
        lines += [f"   {member}" for member in own] + [""]
    if page.reexports:
        lines += [".. rubric:: Re-exported here", ""]
        lines += [f"- :py:obj:`{alias} <{target}>`" for alias, target in page.reexports]
        lines += [""]
    if page.submodules:
        lines += [".. rubric:: Modules", "", ".. autosummary::", ""]
        lines += [f"   {sub.rpartition('.')[2]}" for sub in page.submodules] + [""]
        lines += [".. toctree::", "   :hidden:", ""]
        lines += [f"   {sub}" for sub in page.submodules] + [""]
    for title, members, directive in (
        ("Classes", page.classes, "autoclass"),
        ("Exceptions", page.exceptions, "autoexception"),
        ("Functions", page.functions, "autofunction"),
        ("Constants", page.data, "autodata"),
    ):
        if not members:
            continue
        lines += _heading(title, "-")
        for member in members:
            lines += [f".. {directive}:: {name}.{member}"]
            if directive in ("autoclass", "autoexception"):
                lines += ["   :members:", "   :show-inheritance:"]
            lines += [""]
    return "\n".join(lines)


def _check_targets(pages: dict[str, Page]) -> None:
    """Warn (an error under -W) for a re-export whose home module does not document it."""
    for page in pages.values():
        for alias, target in page.reexports:
            home, _, name = target.rpartition(".")
            own = pages.get(home)
            listed = own is not None and name in (
                own.classes + own.exceptions + own.functions + own.data
            )
            if not listed:
                logger.warning(
                    "%s exports %s, but %s is not in the __all__ of %s, so the reference "
                    "has no page for it",
                    page.module.__name__,
                    alias,
                    name,
                    home,
                )


def _exclude_data(app: Sphinx, pages: dict[str, Page]) -> None:
    """Leave the constants out of numpydoc's validation; :func:`check_data` checks them.

    numpydoc judges a constant by its value's ``__doc__`` (an int has int's, a
    ``Literal`` alias none), not by the ``#:`` comment autodoc shows.
    """
    names = [f"{name}.{member}" for name, page in pages.items() for member in page.data]
    excluder = app.config.numpydoc_validation_excluder
    parts = [excluder.pattern] if excluder is not None else []
    parts += [f"^{re.escape(name)}$" for name in names]
    app.config.numpydoc_validation_excluder = re.compile("|".join(parts))


def check_data(
    app: Sphinx, what: str, name: str, obj: object, options: object, lines: list[str]
) -> None:
    """Warn for an exported constant without a docstring (a ``#:`` comment)."""
    if what != "data" or any(line.strip() for line in lines):
        return
    if any(re.search(p, name) for p in app.config.numpydoc_validation_exclude):
        return
    logger.warning("%s has no docstring: document it with a #: comment above it", name)


def write_pages(app: Sphinx) -> None:
    """Regenerate ``api/generated/<module>.rst`` for every module of the packages."""
    out = Path(app.srcdir) / OUT
    out.mkdir(parents=True, exist_ok=True)
    _PACKAGES.update(app.config.apipages_packages)
    modules = [m for package in app.config.apipages_packages for m in _modules(package)]
    _LOADED.update({m.__name__: m for m in modules})
    names = set(_LOADED)
    pages = {m.__name__: _page(m, names) for m in modules}
    _check_targets(pages)
    wanted = {f"{name}.rst": _render(page) for name, page in pages.items()}
    _exclude_data(app, pages)
    for stale in {p.name for p in out.glob("*.rst")} - set(wanted):
        (out / stale).unlink()
    for filename, text in wanted.items():
        path = out / filename
        # Rewrite only what changed, so that an incremental build rereads only those pages.
        if not path.exists() or path.read_text() != text:
            path.write_text(text)


def setup(app: Sphinx) -> dict[str, object]:
    app.add_config_value("apipages_packages", [], "env")
    app.connect("builder-inited", write_pages)
    # Before numpydoc's handler (priority 500) rewrites the lines.
    app.connect("autodoc-process-docstring", check_data, priority=200)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
