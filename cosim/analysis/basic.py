"""The ``basic`` metric: body height, attitude and drift of the quadruped over a run, and how
much its feet slipped (plants with the ground outputs ``v_slip``, ``slipping``)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from cosim.analysis.columns import QUADRUPED, contract_of
from cosim.analysis.registry import register_metric
from cosim.analysis.settle import BASIC_SETTLE_TIME, settle_time_option
from params.contract import (
    BASE_NAMES,
    BASE_Q_NAMES,
    CONTACT_NAMES,
    GRF_Z_NAMES,
    SLIPPING_NAMES,
    V_SLIP_NAMES,
)

if TYPE_CHECKING:
    from cosim.results.run_folder import RunData


@register_metric("basic")
def basic_metrics(run: RunData, options: Mapping[str, Any]) -> dict[str, Any]:
    """Body height, attitude and drift over the run (after ``settle_time``, default
    :data:`~cosim.analysis.settle.BASIC_SETTLE_TIME`); empty for a run of another contract."""
    r = run.results
    if contract_of(r) != QUADRUPED:
        return {}
    t = r["time"]
    x, y, z, roll, pitch, yaw = (r[BASE_Q_NAMES[n]] for n in BASE_NAMES)
    m = t >= min(settle_time_option(options, BASIC_SETTLE_TIME), t[-1])
    out = {
        "duration": float(t[-1] - t[0]),
        "mean_height": float(np.mean(z[m])),
        "min_height": float(np.min(z)),
        "max_abs_roll": float(np.max(np.abs(roll[m]))),
        "max_abs_pitch": float(np.max(np.abs(pitch[m]))),
        "horizontal_drift": float(np.hypot(x[-1] - x[0], y[-1] - y[0])),
        "final_yaw": float(yaw[-1]),
    }
    if all(run.has(n) for n in GRF_Z_NAMES):
        out["mean_total_fz"] = float(np.mean(sum(r[n][m] for n in GRF_Z_NAMES)))
    if all(run.has(n) for n in (*V_SLIP_NAMES, *SLIPPING_NAMES, *CONTACT_NAMES)):
        out.update(slip_metrics(t, r))
    return out


def slip_metrics(t: np.ndarray, r: Mapping[str, np.ndarray]) -> dict[str, Any]:
    """Per foot (FL, FR, RL, RR): the distance slid (m, the slip speed integrated over the
    samples in which the foot slipped) and the share of its contact samples in which it
    slipped."""
    dt = np.diff(t, prepend=t[0])
    distance, share = [], []
    for leg in range(len(SLIPPING_NAMES)):
        slipping = np.asarray(r[SLIPPING_NAMES[leg]]) != 0
        speed = np.sqrt(sum(np.asarray(r[V_SLIP_NAMES[3 * leg + k]]) ** 2 for k in range(3)))
        contact = np.asarray(r[CONTACT_NAMES[leg]]) != 0
        distance.append(float(np.sum(speed * dt * slipping)))
        share.append(float(slipping.sum() / max(1, contact.sum())))
    return {"slip_distance": distance, "slip_share": share}
