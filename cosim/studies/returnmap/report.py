"""The text ``quadcosim eig`` prints for one analysis (:func:`format_result`)."""

from __future__ import annotations

import numpy as np
from quadcosim.cosim.studies.returnmap.analysis import (
    CHECK_TOLERANCE,
    PERIODIC_TOLERANCE,
    ReturnMapResult,
)
from quadcosim.cosim.studies.returnmap.apex import STATE_NAMES, STATE_SCALES, STATE_UNITS


def format_result(result: ReturnMapResult, label: str = "") -> str:
    """Fixed point, step-size study, eigenvalues, full-state modes, checks and cost."""
    lines = [f"return map {label}".rstrip() + ": apex k -> apex k + 2 on "
             + ", ".join(f"{n} ({u})" for n, u in zip(STATE_NAMES, STATE_UNITS, strict=True))
             + "; velocities in the heading frame"]
    if result.status != "ok":
        lines.append(f"no periodic trot, so no return map: {result.reason}")
        return "\n".join(lines)
    fp = result.fixed_point
    lines.append(f"fixed point (apex at t = {result.apex_time:.4f} s, height "
                 f"{result.apex_height:.4f} m, stride {result.stride_period:.4f} s):")
    lines.append("  " + "  ".join(f"{n} {x:+.5f}" for n, x in zip(STATE_NAMES, fp, strict=True)))
    res = result.periodicity_residual
    lines.append("  F(x*) - x* (unperturbed stride): "
                 + "  ".join(f"{x:+.2e}" for x in res)
                 + ("" if result.periodic else "  -- NOT periodic within "
                    f"{PERIODIC_TOLERANCE} (scaled): the linearization is about a moving point"))
    lines.append("step-size study (step_j = eps * scale_j, scales "
                 + ", ".join(f"{s:g}" for s in STATE_SCALES) + "):")
    lines.append("  eps       spectral radius  change to next eps")
    for r in result.study:
        mark = "  <- chosen" if r.eps == result.eps else ""
        if r.jacobian is None:
            lines.append(f"  {r.eps:<8.0e}  failed: {r.error}")
        else:
            ch = f"{r.change:.2e}" if r.change is not None else "-"
            lines.append(f"  {r.eps:<8.0e}  {r.spectral_radius:15.4f}  {ch:>18}{mark}")
    lines.append(f"eigenvalues (eps = {result.eps:g}):")
    for z in result.eigenvalues:
        lines.append(f"  {z.real:+.4f} {z.imag:+.4f}i   |lambda| = {abs(z):.4f}")
    lines.append(f"spectral radius: {result.spectral_radius:.4f} "
                 f"({'stable' if result.spectral_radius < 1 else 'UNSTABLE'} linearization)")
    rz = result.realization
    if rz is not None:
        lines.append(f"full-state modes seen by the six states (ERA on the Markov parameters of "
                     f"{len(result.markov)} strides, order {rz.order}):")
        for z in rz.eigenvalues:
            lines.append(f"  {z.real:+.4f} {z.imag:+.4f}i   |lambda| = {abs(z):.4f}")
        lines.append(f"spectral radius (full): {result.spectral_radius_full:.4f}")
    for c in result.checks:
        lines.append(f"linearization check, amplitude {c.amplitude:g} x scale (delta0 = "
                     + " ".join(f"{x:+.1e}" for x in c.delta0) + "):")
        head = "  stride  |d| simulated  |A^k d0|   decay error"
        if c.predicted_full is not None:
            head += "  |ERA pred|  decay error"
        lines.append(head)
        e_a = c.decay_error()
        n_a = c.norms(c.predicted)
        e_f = c.decay_error(True) if c.predicted_full is not None else None
        n_f = c.norms(c.predicted_full) if c.predicted_full is not None else None
        for k in range(len(c.simulated)):
            row = (f"  {k + 1:6d}  {c.norm_simulated[k]:13.3e}  {n_a[k]:9.3e}  "
                   f"{100 * e_a[k]:9.1f} %")
            if e_f is not None:
                row += f"  {n_f[k]:10.3e}  {100 * e_f[k]:9.1f} %"
            lines.append(row)
        summary = f"  max decay error: A^k {100 * np.max(e_a):.1f} %"
        if e_f is not None:
            summary += f", ERA {100 * np.max(e_f):.1f} %"
        lines.append(summary + f" (aim < {100 * CHECK_TOLERANCE:.0f} %)")
    lines.append(f"cost: {result.runs} perturbed runs, {result.sim_time:.1f} s simulated, "
                 f"{result.wall_time:.1f} s wall")
    return "\n".join(lines)
