"""The study notebooks in ``notebooks/`` run top to bottom and are stored without outputs.

Each notebook runs in a fresh Jupyter kernel of *this* interpreter (a kernel
spec written for the test, so a ``python3`` spec installed elsewhere on the
machine cannot pick another Python), with the notebook's folder as working
directory and ``OPENBLAS_NUM_THREADS=1`` (the models are small: BLAS threads
only contend for the cores, and single-threaded runs take half the time).
A cell that raises fails that notebook's test with the cell's traceback.

The notebooks are independent kernels, so they run concurrently (once per
module, in the ``executed`` fixture): one after the other they take ~36 s
here, concurrently on two cores ~20 s.
"""

from __future__ import annotations

import asyncio
import json
import sys
from pathlib import Path

import nbformat
import pytest
from jupyter_client.kernelspec import KernelSpecManager
from jupyter_client.manager import AsyncKernelManager
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError

NOTEBOOK_DIR = Path(__file__).resolve().parents[1] / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))
#: The study notebooks the README promises; more may be added, none may go missing.
REQUIRED = {
    "01_reproduce_paper.ipynb",
    "02_solver_comparison.ipynb",
    "03_tuning.ipynb",
    "04_controller_reuse.ipynb",
}
#: Seconds one cell may take.  No cell takes more than ~10 s here, even with
#: the four notebooks sharing two cores; a cell that hangs (a solver that never
#: returns) fails instead of stalling the suite.
CELL_TIMEOUT_S = 300
#: Seconds a kernel may take to start and answer (imports of numpy, CasADi).
STARTUP_TIMEOUT_S = 120
KERNEL_NAME = "formctl-test-python"
KERNEL_ENV = {"OPENBLAS_NUM_THREADS": "1"}


#: Every test here is the notebook tier (-m notebook).
pytestmark = pytest.mark.notebook


def _ids(paths: list[Path]) -> list[str]:
    return [p.stem for p in paths]


def test_required_notebooks_exist():
    assert {p.name for p in NOTEBOOKS} >= REQUIRED


@pytest.mark.parametrize("path", NOTEBOOKS, ids=_ids(NOTEBOOKS))
def test_notebook_is_stored_without_outputs(path: Path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    for n, cell in enumerate(nb.cells):
        if cell.cell_type != "code":
            continue
        assert cell.outputs == [], f"{path.name} cell {n} has stored outputs"
        assert cell.execution_count is None, f"{path.name} cell {n} has an execution count"


def _kernel_specs(root: Path) -> KernelSpecManager:
    """A kernel spec that starts ipykernel on the interpreter running the tests."""
    spec_dir = root / KERNEL_NAME
    spec_dir.mkdir()
    spec = {
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "formctl tests",
        "language": "python",
        "env": KERNEL_ENV,
    }
    (spec_dir / "kernel.json").write_text(json.dumps(spec), encoding="utf-8")
    return KernelSpecManager(kernel_dirs=[str(root)], ensure_native_kernel=False)


async def _execute(path: Path, specs: KernelSpecManager) -> CellExecutionError | None:
    nb = nbformat.read(path, as_version=4)
    km = AsyncKernelManager(kernel_name=KERNEL_NAME, kernel_spec_manager=specs)
    client = NotebookClient(
        nb,
        km=km,
        timeout=CELL_TIMEOUT_S,
        startup_timeout=STARTUP_TIMEOUT_S,
        resources={"metadata": {"path": str(path.parent)}},
    )
    try:
        await client.async_execute()
    except CellExecutionError as exc:
        return exc
    return None


@pytest.fixture(scope="module")
def executed(tmp_path_factory: pytest.TempPathFactory) -> dict[Path, BaseException | None]:
    """Every notebook executed once: path -> the error that stopped it, or None."""
    specs = _kernel_specs(tmp_path_factory.mktemp("kernels"))

    async def run_all() -> list[BaseException | None]:
        jobs = (_execute(p, specs) for p in NOTEBOOKS)
        return await asyncio.gather(*jobs, return_exceptions=True)

    with pytest.MonkeyPatch.context() as mp:
        # Connection files go to a fresh folder, not the user's Jupyter runtime dir.
        mp.setenv("JUPYTER_RUNTIME_DIR", str(tmp_path_factory.mktemp("runtime")))
        results = asyncio.run(run_all())
    return dict(zip(NOTEBOOKS, results, strict=True))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=_ids(NOTEBOOKS))
def test_notebook_runs(path: Path, executed: dict[Path, BaseException | None]):
    error = executed[path]
    if isinstance(error, CellExecutionError):
        pytest.fail(f"{path.name}: a cell failed\n{error}", pytrace=False)
    if error is not None:
        raise error
