"""The standard figures of a run, or of several runs overlaid (matplotlib, Agg, PNG).

:func:`plot_runs` writes every figure that the runs' columns allow:

=================  ==============================================================
``height.png``     body CoG height q[3]
``attitude.png``   roll q[4], pitch q[5], yaw q[6] (and a yaw command if recorded)
``velocity.png``   forward / sideways velocity in the heading frame
                   (:func:`cosim.analysis.frames.body_heading_velocity`) and yaw rate, against
                   the commands found in :data:`COMMAND_COLUMNS`
``gait.png``       contact[1..4] per foot as bars, and the controller's ``phase`` output
``torques.png``    T[1..12], one panel per joint type, one colour per leg
``grf.png``        vertical ground reaction force per foot and their sum
=================  ==============================================================

The first three need a run of the quadruped's contract (:func:`cosim.analysis.columns.run_contract`)
with its ``dq``; the others the contract's ``contact``, ``T`` or ``grf`` columns. Runs are told
apart by colour (single-curve panels) or line style (per-leg panels) and by the legend (the
run's scenario or folder name).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from quadcosim.cosim.analysis.columns import run_contract
from quadcosim.cosim.analysis.frames import body_heading_velocity
from quadcosim.cosim.results.reading import RunData
from quadcosim.params.contract import (
    ATTITUDE,
    BASE_NAMES,
    BASE_Q_NAMES,
    CONTACT_NAMES,
    DQ_NAMES,
    GRF_NAMES,
    GRF_Z_NAMES,
    JOINTS,
    LEGS,
    QUADRUPED,
    T_NAMES,
    YAW,
    contact_name,
    dq_name,
    q_name,
    torque_name,
)

#: command inputs of a controller the plots look for (first name found is used), per quantity
COMMAND_COLUMNS: dict[str, tuple[str, ...]] = {
    "forward": ("command[1]", "v_des[1]", "v_cmd[1]", "vx_des", "cmd.vx", "v_x_des"),
    "sideways": ("command[2]", "v_des[2]", "v_cmd[2]", "vy_des", "cmd.vy", "v_y_des"),
    "yaw_rate": ("yaw_rate_des", "omega_des", "cmd.yaw_rate"),
    "yaw": ("command[3]", "yaw_des", "psi_des", "cmd.yaw"),
}
_STYLES = ("-", "--", ":", "-.")


def _pyplot():
    # matplotlib on first use: reading runs and computing metrics do not need it
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _command(run: RunData, quantity: str) -> np.ndarray | None:
    for name in COMMAND_COLUMNS[quantity]:
        if run.has(name):
            return run.column(name)
    return None


def _save(fig, path: Path, written: list[Path]) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    written.append(path)


def plot_runs(runs: Sequence[RunData], out_dir: Path) -> list[Path]:
    """Write the standard figures of ``runs`` (overlaid) into ``out_dir``; returns the files."""
    plt = _pyplot()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    runs = list(runs)
    labels = [r.label for r in runs]
    if len(set(labels)) < len(labels):  # same configuration twice: tell them apart by folder
        for r in runs:
            r.summary = {**r.summary, "label": f"{r.label} ({r.path.name})"}
    with_q = [r for r in runs if run_contract(r) == QUADRUPED
              and all(r.has(n) for n in DQ_NAMES)]
    try:
        if with_q:
            _height(plt, with_q, out_dir, written)
            _attitude(plt, with_q, out_dir, written)
            _velocity(plt, with_q, out_dir, written)
        with_contact = [r for r in runs if all(r.has(n) for n in CONTACT_NAMES)]
        if with_contact:
            _gait(plt, with_contact, out_dir, written)
        with_t = [r for r in runs if all(r.has(n) for n in T_NAMES)]
        if with_t:
            _torques(plt, with_t, out_dir, written)
        with_grf = [r for r in runs if all(r.has(n) for n in GRF_NAMES)]
        if with_grf:
            _grf(plt, with_grf, out_dir, written)
    finally:
        plt.close("all")
    return written


def _height(plt, runs, out_dir, written) -> None:
    fig, ax = plt.subplots(figsize=(8, 3.5))
    for i, run in enumerate(runs):
        ax.plot(run.column("time"), run.column(BASE_Q_NAMES["z"]), color=f"C{i}",
                label=run.label)
        fall = run.summary.get("fall")
        if fall:
            ax.axvline(fall["time"], color=f"C{i}", ls=":", lw=1)
    ax.set(xlabel="time (s)", ylabel=f"body height {BASE_Q_NAMES['z']} (m)",
           title="Body CoG height")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    _save(fig, out_dir / "height.png", written)


def _attitude(plt, runs, out_dir, written) -> None:
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    angles = range(len(BASE_NAMES))[ATTITUDE]
    for ax, k in zip(axes, angles, strict=True):
        for i, run in enumerate(runs):
            ax.plot(run.column("time"), run.column(q_name(k)), color=f"C{i}",
                    label=run.label)
            if k == YAW:
                cmd = _command(run, "yaw")
                if cmd is not None:
                    ax.plot(run.column("time"), cmd, color=f"C{i}", ls="--", lw=1,
                            label=f"{run.label}: command")
        ax.set_ylabel(f"{BASE_NAMES[k]} {q_name(k)} (rad)")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    axes[0].set_title("Body attitude (roll, pitch, yaw about the world axes)")
    axes[-1].set_xlabel("time (s)")
    _save(fig, out_dir / "attitude.png", written)


def _velocity(plt, runs, out_dir, written) -> None:
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    labels = ("forward velocity (m/s)", "sideways velocity (m/s)",
              f"yaw rate {dq_name(YAW)} (rad/s)")
    for i, run in enumerate(runs):
        t = run.column("time")
        fwd, side = body_heading_velocity(run.results)
        for ax, y, quantity in zip(axes, (fwd, side, run.column(dq_name(YAW))),
                                   ("forward", "sideways", "yaw_rate"), strict=True):
            ax.plot(t, y, color=f"C{i}", lw=1, label=run.label)
            cmd = _command(run, quantity)
            if cmd is not None:
                ax.plot(t, cmd, color=f"C{i}", ls="--", lw=1.5, label=f"{run.label}: command")
    for ax, label in zip(axes, labels, strict=True):
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    has_cmd = any(_command(r, q) is not None for r in runs
                  for q in ("forward", "sideways", "yaw_rate"))
    axes[0].set_title("CoG velocity in the heading frame"
                      + (" against the command (dashed)" if has_cmd else ""))
    axes[0].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    _save(fig, out_dir / "velocity.png", written)


def contact_intervals(t: np.ndarray, contact: np.ndarray) -> list[tuple[float, float]]:
    """``[(start, duration), ...]`` of the intervals where ``contact`` is true."""
    c = np.asarray(contact) > 0.5
    if not c.any():
        return []
    edges = np.flatnonzero(np.diff(c.astype(np.int8)))
    starts = [0] if c[0] else []
    ends = []
    for e in edges:
        (ends if c[e] else starts).append(e + 1)
    if c[-1]:
        ends.append(len(c) - 1)
    return [(float(t[a]), float(t[b] - t[a])) for a, b in zip(starts, ends, strict=True)]


def _gait(plt, runs, out_dir, written) -> None:
    with_phase = any(r.has("phase") for r in runs)
    rows = len(runs) + (1 if with_phase else 0)
    fig, axes = plt.subplots(rows, 1, figsize=(9, 1.6 + 1.3 * rows), sharex=True, squeeze=False)
    axes = axes[:, 0]
    for i, run in enumerate(runs):
        ax = axes[i]
        t = run.column("time")
        for k in range(len(LEGS)):
            bars = contact_intervals(t, run.column(contact_name(k)))
            ax.broken_barh(bars, (len(LEGS) - 1 - k - 0.4, 0.8), color=f"C{k}")
        ax.set_yticks(range(len(LEGS)), list(reversed(LEGS)))
        ax.set_ylabel(run.label, fontsize=8)
        ax.set_ylim(-0.6, len(LEGS) - 0.4)
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_title("Gait diagram: foot contact (bars)"
                      + (" and controller phase" if with_phase else ""))
    if with_phase:
        ax = axes[-1]
        for i, run in enumerate(runs):
            if run.has("phase"):
                ax.step(run.column("time"), run.column("phase"), where="post", color=f"C{i}",
                        label=run.label)
        ax.set_ylabel("phase")
        ax.legend(loc="best", fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    _save(fig, out_dir / "gait.png", written)


def _torques(plt, runs, out_dir, written) -> None:
    fig, axes = plt.subplots(len(JOINTS), 1, figsize=(8, 7), sharex=True)
    for j, (ax, joint) in enumerate(zip(axes, JOINTS, strict=True)):
        for i, run in enumerate(runs):
            t = run.column("time")
            for k, leg in enumerate(LEGS):
                ax.plot(t, run.column(torque_name(k, j)), color=f"C{k}",
                        ls=_STYLES[i % len(_STYLES)], lw=1,
                        label=f"{leg}" + (f" ({run.label})" if len(runs) > 1 else ""))
        ax.set_ylabel(f"{joint} torque (N m)")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=6 if len(runs) > 1 else 7,
                   ncol=4 if len(runs) == 1 else 2)
    axes[0].set_title("Joint torques T" + (" (line style = run)" if len(runs) > 1 else ""))
    axes[-1].set_xlabel("time (s)")
    _save(fig, out_dir / "torques.png", written)


def _grf(plt, runs, out_dir, written) -> None:
    fig, axes = plt.subplots(len(LEGS) + 1, 1, figsize=(8, 9), sharex=True)
    for i, run in enumerate(runs):
        t = run.column("time")
        total = np.zeros_like(t)
        for k, (leg, name) in enumerate(zip(LEGS, GRF_Z_NAMES, strict=True)):
            fz = run.column(name)
            total += fz
            axes[k].plot(t, fz, color=f"C{i}", lw=1, label=run.label)
            axes[k].set_ylabel(f"{leg} f_z (N)")
        axes[-1].plot(t, total, color=f"C{i}", lw=1, label=run.label)
    axes[-1].set_ylabel("sum f_z (N)")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].set_title("Vertical ground reaction forces")
    axes[0].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    _save(fig, out_dir / "grf.png", written)
