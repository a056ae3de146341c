"""Before/after figure of offset-free tracking: nominal runs, and a 20 % heavier vehicle.

Writes ``docs/figures/offset_free.png``: the worst follower's formation error on the nominal
``turn`` and ``comprehensive`` runs with ``controller.offset_free`` false (the paper's) and true
(the default), and the leader's altitude on comprehensive with ``plant.mass_scale = 1.2``.

    python benchmarks/offset_free_figure.py
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from sims.evaluation.metrics import formation_errors
from sims.runner import simulate
from sims.scenario import load_scenario

OUT = Path(__file__).resolve().parents[1] / "docs" / "figures" / "offset_free.png"


def fly(name: str, offset_free: bool, **overrides):
    s = load_scenario(name).with_overrides(controller={"offset_free": offset_free}, **overrides)
    return simulate(s).log


def main() -> None:
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.2))
    for ax, name in zip(axes[:2], ("turn", "comprehensive"), strict=True):
        for of, style in ((False, "--"), (True, "-")):
            log = fly(name, of)
            err = formation_errors(log.states, log.offsets).max(axis=1)
            label = "offset_free = true" if of else "offset_free = false (paper)"
            ax.plot(log.t, err, style, label=f"{label}: RMS {np.sqrt(np.mean(err**2)):.3f} m")
        ax.set(xlabel="t [s]", ylabel="worst formation error [m]", title=f"{name}, nominal")
        ax.legend(fontsize="small")
        ax.grid(alpha=0.3)
    ax = axes[2]
    for of, style in ((False, "--"), (True, "-")):
        log = fly("comprehensive", of, plant={"mass_scale": 1.2})
        ax.plot(log.t, -log.states[:, 0, 2], style, label=f"offset_free = {str(of).lower()}")
    ax.plot(log.t, log.leader_reference[:, 2], ":", color="black", label="leader's reference")
    ax.set(xlabel="t [s]", ylabel="leader altitude [m]", title="comprehensive, mass x 1.2")
    ax.legend(fontsize="small")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(OUT, dpi=110)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
