"""The eigenvalue figure of ``quadcosim eig``: one or more analyses against the unit circle."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from quadcosim.cosim.studies.returnmap.analysis import ReturnMapResult


def plot_eigenvalues(results: Sequence[tuple[str, ReturnMapResult]], path: Path,
                     reference: Sequence[tuple[str, float]] = ()) -> Path:
    """Eigenvalues of one or more results against the unit circle (PNG, matplotlib Agg).

    Parameters
    ----------
    results : sequence of (label, ReturnMapResult)
        Open markers: eigenvalues of the 6x6 Jacobian; filled: the full-state modes (ERA).
        Results without eigenvalues are listed in the legend as "no periodic trot".
    path : Path
        The PNG to write.
    reference : sequence of (label, radius)
        Circles drawn dashed (e.g. the thesis's spectral radii).
    """
    # lazy: pyplot is slow to import and the Agg backend must be chosen before it; the sweep
    # workers import this package and never draw
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 5.5))
    th = np.linspace(0, 2 * np.pi, 361)
    ax.plot(np.cos(th), np.sin(th), "k-", lw=1, label="unit circle")
    for label, r in reference:
        ax.plot(r * np.cos(th), r * np.sin(th), "--", lw=0.8, label=f"{label}: {r:g}")
    markers = "oxs^vD"
    for i, (label, res) in enumerate(results):
        if res.eigenvalues is None:
            ax.plot([], [], " ", label=f"{label}: no periodic trot")
            continue
        ev = res.eigenvalues
        (line,) = ax.plot(ev.real, ev.imag, markers[i % len(markers)], ms=7, mfc="none",
                          label=f"{label}: 6x6 Jacobian, rho = {res.spectral_radius:.3f}")
        if res.realization is not None:
            full = res.realization.eigenvalues
            ax.plot(full.real, full.imag, markers[i % len(markers)], ms=4,
                    color=line.get_color(), label=f"{label}: full-state modes (ERA), rho = "
                    f"{res.spectral_radius_full:.3f}")
    ax.axhline(0, color="0.8", lw=0.5)
    ax.axvline(0, color="0.8", lw=0.5)
    lim = max([1.1] + [1.1 * float(np.max(np.abs(r.eigenvalues))) for _, r in results
                       if r.eigenvalues is not None] + [1.1 * r for _, r in reference])
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xlabel("Re lambda")
    ax.set_ylabel("Im lambda")
    ax.set_title("return-map eigenvalues (apex k -> k + 2)")
    ax.legend(loc="upper left", fontsize=7)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path
