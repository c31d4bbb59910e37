"""Shared by the scenario tests (``tests/scenarios/``): runs, figures, reference curves.

Every scenario run goes through the real FMUs and the master (:func:`cosim.run.runner.run`) and is
done once per pytest session (:func:`scenario_run` caches it), so a test of the targets, a
comparison figure and the reference-curve check share one run. Run folders and figures go to
:data:`ARTIFACTS` (under ``build/``, which git ignores).

Environment switches (both regenerate committed files; leave them unset in CI):

``QUADCOSIM_UPDATE_REFERENCES=1``
    ``tests/scenarios/test_reference_curves.py`` rewrites the reference curves in
    :data:`REFERENCE_DIR`
    from the current runs instead of comparing against them.
``QUADCOSIM_DOCS_FIGURES=1``
    the tests also copy their thesis-style comparison figures to :data:`DOCS_DIR`.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
from quadcosim.controller.params import Terrain
from quadcosim.cosim.analysis.scenario_metrics import signal
from quadcosim.cosim.config.load import load_system
from quadcosim.cosim.config.scenario import load_scenario
from quadcosim.cosim.export.builder import FMU_SPECS, ROOT, build_fmu
from quadcosim.cosim.results.reading import RunData, read_run
from quadcosim.cosim.run.runner import RunRequest, run
from quadcosim.cosim.viz.plots import plot_runs
from quadcosim.params.contract import BASE_Q_NAMES

ARTIFACTS = ROOT / "build" / "test-artifacts" / "scenarios"
#: stride period of the tuned trot in place (s, between FL touchdowns): measured, pinned by
#: scenarios/test_steady_trot.py
TROT_STRIDE_PERIOD = 0.626
REFERENCE_DIR = Path(__file__).parent / "reference"
DOCS_DIR = ROOT / "docs" / "scenarios"
UPDATE_REFERENCES = os.environ.get("QUADCOSIM_UPDATE_REFERENCES") == "1"
DOCS_FIGURES = os.environ.get("QUADCOSIM_DOCS_FIGURES") == "1"

#: the controller's switches of params/raibert.toml [terrain]
TERRAIN_SWITCHES = tuple(f.name for f in fields(Terrain) if f.metadata["kind"] is bool)
#: variant -> (system, start values applied after the scenario's, label): the controllers the
#: scenario tests compare
VARIANTS: dict[str, tuple[str, dict[str, Any], str]] = {
    "tuned": ("trot", {}, "Raibert, tuned gains"),
    "empirical": ("trot", {"controller.control.gain_set": "empirical"},
                  "Raibert, thesis table 4.1 (empirical)"),
    "optimized": ("trot", {"controller.control.gain_set": "optimized"},
                  "Raibert, thesis table 4.2 (eigenvalue-optimized)"),
    "standpd": ("stand", {}, "StandPD (joint PD, standing)"),
    # the terrain scenarios turn the controller's [terrain] switches on; these turn them off
    "no-terrain": ("trot", {f"controller.terrain.{k}": False for k in TERRAIN_SWITCHES},
                   "Raibert, tuned gains, terrain switches off (thesis's flat floor)"),
    # and the flat scenarios run with them on
    "terrain": ("trot", {f"controller.terrain.{k}": True for k in TERRAIN_SWITCHES},
                "Raibert, tuned gains, terrain switches on"),
}


@dataclass
class ScenarioRun:
    """One finished scenario run: its folder, summary and recorded columns."""

    name: str
    variant: str
    data: RunData

    @property
    def summary(self) -> dict[str, Any]:
        return self.data.summary

    @property
    def cols(self) -> np.ndarray:
        return self.data.results

    @property
    def targets(self) -> dict[str, dict[str, Any]]:
        """Target name -> its entry in ``summary.json`` (``value``, ``met``, ...)."""
        t = self.summary["metrics"].get("targets", {})
        return {e["name"]: e for e in t.get("targets", [])}

    @property
    def all_met(self) -> bool:
        return bool(self.summary["metrics"]["targets"]["all_met"])

    @property
    def fell(self) -> bool:
        return bool(self.summary["fell"])

    @property
    def fall_time(self) -> float | None:
        return self.summary["fall"]["time"] if self.summary.get("fall") else None


_CACHE: dict[tuple[str, str], ScenarioRun] = {}
#: the FMUs the scenario runs use (``build/fmu``, rebuilt when their inputs changed)
FMUS = ("plant", "raibert", "standpd")
_built: list[bool] = []


def ensure_fmus() -> None:
    """Build the FMUs of :data:`FMUS` if they are stale (once a session)."""
    if not _built:
        for name in FMUS:
            build_fmu(FMU_SPECS[name])
        _built.append(True)


def scenario_run(name: str, variant: str = "tuned") -> ScenarioRun:
    """Run scenario ``name`` with one of :data:`VARIANTS` through the master (once a session)."""
    key = (name, variant)
    if key not in _CACHE:
        ensure_fmus()
        system_name, starts, label = VARIANTS[variant]
        system = load_system(system_name)
        out = ARTIFACTS / f"{name}-{variant}"
        if out.exists():
            shutil.rmtree(out)
        res = run(RunRequest(system=system, scenario=load_scenario(name), out_dir=out,
                             plots=False, extra_summary={"label": f"{name}: {label}"},
                             overrides=dict(starts)))
        _CACHE[key] = ScenarioRun(name, variant, read_run(res.run_dir))
    return _CACHE[key]


# ------------------------------------------------------------------------------ figures
#: resolution of the figures in ARTIFACTS and of the smaller copies in DOCS_DIR (dots per inch)
FIGURE_DPI, DOCS_DPI = 90, 60
#: signal -> (axis label, scale to the plotted unit)
PLOTTED: dict[str, tuple[str, float]] = {
    "roll": (f"roll {BASE_Q_NAMES['roll']} (rad)", 1.0),
    "pitch": (f"pitch {BASE_Q_NAMES['pitch']} (rad)", 1.0),
    "yaw": (f"yaw {BASE_Q_NAMES['yaw']} (deg)", 180.0 / np.pi),
    "vx": ("forward velocity (m/s)", 1.0),
    "vy": ("sideways velocity (m/s)", 1.0),
    "z": (f"body height {BASE_Q_NAMES['z']} (m)", 1.0),
}


def comparison_figure(runs: Sequence[ScenarioRun], signals: Sequence[str], path: Path,
                      title: str, marks: Sequence[float] = (),
                      commands: Mapping[str, str] | None = None) -> Path:
    """A thesis-style figure: ``signals`` over time, one panel each, the runs overlaid.

    Parameters
    ----------
    runs : sequence of ScenarioRun
        Overlaid, in this order (colours C0, C1, ...); a fall is marked by a dotted line and
        the axes are scaled to the runs that did not fall.
    signals : sequence of str
        Keys of :data:`PLOTTED`.
    path : Path
        PNG to write (parent folders created).
    marks : sequence of float
        Times (s) drawn as grey vertical lines (the disturbance).
    commands : mapping, optional
        Signal -> recorded command column drawn dashed (``{"vx": "vx_des"}``).
    """
    # matplotlib on first use: the scenario tests without figures do not need it
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(len(signals), 1, figsize=(8, 2.3 * len(signals) + 0.6),
                             sharex=True, squeeze=False)
    try:
        for ax, name in zip(axes[:, 0], signals, strict=True):
            label, scale = PLOTTED[name]
            for i, r in enumerate(runs):
                t = r.cols["time"]
                ax.plot(t, scale * signal(r.cols, name), color=f"C{i}", lw=1,
                        label=r.data.label.split(": ", 1)[-1])
                if r.fall_time is not None:
                    ax.axvline(r.fall_time, color=f"C{i}", ls=":", lw=1)
                if commands and name in commands and i == 0:
                    ax.plot(t, scale * np.asarray(r.cols[commands[name]]), color="k", ls="--",
                            lw=1, label="command")
            for m in marks:
                ax.axvline(m, color="0.6", lw=0.8)
            standing = [scale * signal(r.cols, name) for r in runs if r.fall_time is None]
            if standing and len(standing) < len(runs):  # a fall must not squash the others
                lo = min(float(y.min()) for y in standing)
                hi = max(float(y.max()) for y in standing)
                pad = 0.15 * (hi - lo) or 0.01
                ax.set_ylim(lo - pad, hi + pad)
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
        axes[0, 0].legend(loc="best", fontsize=7)
        axes[0, 0].set_title(title, fontsize=10)
        axes[-1, 0].set_xlabel("time (s)")
        fig.tight_layout()
        fig.savefig(path, dpi=FIGURE_DPI)
        if DOCS_FIGURES:
            DOCS_DIR.mkdir(parents=True, exist_ok=True)
            fig.savefig(DOCS_DIR / path.name, dpi=DOCS_DPI)
    finally:
        plt.close(fig)
    return path


def overlay_standard_figures(runs: Sequence[ScenarioRun], folder: str) -> list[Path]:
    """The standard figures of :func:`cosim.viz.plots.plot_runs`, the runs overlaid."""
    return plot_runs([r.data for r in runs], ARTIFACTS / folder)


# ------------------------------------------------------------------------------ reference curves
#: sample spacing of the stored reference curves (s): 31 samples per 0.62 s stride
REFERENCE_STEP = 0.02
#: signal -> (column in results.csv or a signal of cosim.analysis.scenario_metrics, tolerance,
#: unit):
#: the band around the reference is its min/max over +-REFERENCE_WINDOW widened by the tolerance
REFERENCE_SIGNALS: dict[str, tuple[str, float, str]] = {
    "x": (BASE_Q_NAMES["x"], 0.01, "m"),
    "y": (BASE_Q_NAMES["y"], 0.01, "m"),
    "z": ("z", 0.003, "m"),
    "roll": ("roll", 0.005, "rad"),
    "pitch": ("pitch", 0.005, "rad"),
    "yaw": ("yaw", 0.005, "rad"),
    "vx": ("vx", 0.03, "m/s"),
    "vy": ("vy", 0.03, "m/s"),
}
#: half width of the time window of the band (s): two reference samples, so that a touchdown one
#: or two milliseconds earlier does not count as a different curve
REFERENCE_WINDOW = 0.04


def reference_curves(r: ScenarioRun) -> dict[str, np.ndarray]:
    """The run's :data:`REFERENCE_SIGNALS` every :data:`REFERENCE_STEP` (``time`` first)."""
    t = np.asarray(r.cols["time"], dtype=float)
    h = float(t[1] - t[0])
    every = max(1, round(REFERENCE_STEP / h))
    out = {"time": t[::every]}
    for name, (source, _, _) in REFERENCE_SIGNALS.items():
        y = signal(r.cols, source) if source in PLOTTED else np.asarray(r.cols[source], float)
        out[name] = y[::every]
    return out


def reference_path(name: str) -> Path:
    return REFERENCE_DIR / f"{name}.csv"


def write_reference(name: str, curves: Mapping[str, np.ndarray]) -> Path:
    """Write reference curves as CSV (header of names, 4 significant digits: 0.1 mm of height,
    1e-5 rad of a 0.01 rad angle)."""
    REFERENCE_DIR.mkdir(parents=True, exist_ok=True)
    path = reference_path(name)
    names = list(curves)
    data = np.column_stack([curves[n] for n in names])
    np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.4g")
    return path


def read_reference(name: str) -> dict[str, np.ndarray]:
    """The stored reference curves of scenario ``name``."""
    path = reference_path(name)
    data = np.genfromtxt(path, delimiter=",", names=True)
    return {n: np.asarray(data[n], dtype=float) for n in data.dtype.names}


def band(t_ref: np.ndarray, y_ref: np.ndarray, tol: float,
         window: float = REFERENCE_WINDOW) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper edge of the tolerance band around a reference curve, on ``t_ref``.

    The band at ``t`` spans the reference's min..max over ``[t - window, t + window]``, widened
    by ``tol`` (the idea of FMPy's ``validate_signal``, with absolute numbers).
    """
    dt = float(t_ref[1] - t_ref[0])
    k = max(0, round(window / dt))
    padded = np.pad(y_ref, k, mode="edge")
    view = np.lib.stride_tricks.sliding_window_view(padded, 2 * k + 1)
    return view.min(axis=1) - tol, view.max(axis=1) + tol


def outside_band(curves: Mapping[str, np.ndarray], ref: Mapping[str, np.ndarray]
                 ) -> dict[str, np.ndarray]:
    """Signal -> times (s) at which the run leaves the band around the reference."""
    out = {}
    t = curves["time"]
    for name, (_, tol, _) in REFERENCE_SIGNALS.items():
        lo, hi = band(ref["time"], ref[name], tol)
        lo_i, hi_i = np.interp(t, ref["time"], lo), np.interp(t, ref["time"], hi)
        y = curves[name]
        inside = (t >= ref["time"][0]) & (t <= ref["time"][-1])
        bad = inside & ((y < lo_i) | (y > hi_i))
        if bad.any():
            out[name] = t[bad]
    return out


def reference_figure(name: str, curves: Mapping[str, np.ndarray],
                     ref: Mapping[str, np.ndarray], path: Path) -> Path:
    """Every reference signal with its band and the current run; where it leaves, in red."""
    # matplotlib on first use (see comparison_figure)
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    names = list(REFERENCE_SIGNALS)
    fig, axes = plt.subplots(len(names), 1, figsize=(8, 1.6 * len(names) + 0.8), sharex=True)
    bad = outside_band(curves, ref)
    try:
        for ax, sig in zip(axes, names, strict=True):
            _, tol, unit = REFERENCE_SIGNALS[sig]
            lo, hi = band(ref["time"], ref[sig], tol)
            ax.fill_between(ref["time"], lo, hi, color="0.85", label="reference band")
            ax.plot(ref["time"], ref[sig], color="0.4", lw=0.8, label="reference")
            ax.plot(curves["time"], curves[sig], color="C0", lw=1, label="this run")
            if sig in bad:
                y = np.interp(bad[sig], curves["time"], curves[sig])
                ax.plot(bad[sig], y, "r.", ms=3, label="outside the band")
            ax.set_ylabel(f"{sig} ({unit})", fontsize=8)
            ax.grid(alpha=0.3)
        axes[0].legend(loc="best", fontsize=7, ncol=4)
        axes[0].set_title(f"{name}: this run against the stored reference curves", fontsize=10)
        axes[-1].set_xlabel("time (s)")
        fig.tight_layout()
        fig.savefig(path, dpi=80)
    finally:
        plt.close(fig)
    return path
