"""The ``basic`` metric: body height, attitude and drift of a robot over a run, and how much its
feet slipped (plants with the ground outputs ``v_slip``, ``slipping``), named by the plant's
contract (docs/contract.md)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from quadcosim.cosim.analysis.columns import run_contract
from quadcosim.cosim.analysis.registry import register_metric
from quadcosim.cosim.analysis.settle import BASIC_SETTLE_TIME, settle_time_option
from quadcosim.params.contract import vector_names

if TYPE_CHECKING:
    from quadcosim.cosim.results.reading import RunData


@register_metric("basic")
def basic_metrics(run: RunData, options: Mapping[str, Any]) -> dict[str, Any]:
    """Body height, attitude and drift over the run (after ``settle_time``, default
    :data:`~cosim.analysis.settle.BASIC_SETTLE_TIME`), from the names of the plant's contract
    (:class:`params.contract.Contract`): mean and lowest ``height``, the largest magnitude of
    each of its ``tilts`` (``max_abs_<coordinate>``), the horizontal drift of its body
    position coordinates, the final ``yaw`` where the robot has one; empty for a run whose
    plant meets no contract."""
    r = run.results
    robot = run_contract(run)
    if robot is None or not all(run.has(n) for n in robot.q_names):
        return {}
    t = r["time"]
    q = dict(zip(robot.coordinates, (r[n] for n in robot.q_names), strict=True))
    z = r[robot.height]
    m = t >= min(settle_time_option(options, BASIC_SETTLE_TIME), t[-1])
    out: dict[str, Any] = {
        "duration": float(t[-1] - t[0]),
        "mean_height": float(np.mean(z[m])),
        "min_height": float(np.min(z)),
    }
    for name in robot.tilts:
        coordinate = robot.label(name).split()[0]
        out[f"max_abs_{coordinate}"] = float(np.max(np.abs(r[name][m])))
    x = r[robot.forward]
    y = q.get("y")
    out["horizontal_drift"] = float(np.hypot(x[-1] - x[0], 0.0 if y is None else y[-1] - y[0]))
    if "yaw" in q:
        out["final_yaw"] = float(q["yaw"][-1])
    if robot.grf_z and all(run.has(n) for n in robot.grf_z):
        out["mean_total_fz"] = float(np.mean(sum(r[n][m] for n in robot.grf_z)))
    slip = slip_names(robot.n_feet)
    if all(run.has(n) for n in (*slip[0], *slip[1], *robot.contact_names)):
        out.update(slip_metrics(t, r, robot.contact_names, *slip))
    return out


def slip_names(n_feet: int) -> tuple[list[str], list[str]]:
    """The names of a plant's ground outputs (docs/contract.md): ``v_slip`` (x, y, z per foot,
    world frame) and ``slipping`` (per foot)."""
    return vector_names("v_slip", 3 * n_feet), vector_names("slipping", n_feet)


def slip_metrics(t: np.ndarray, r: Mapping[str, np.ndarray], contact_names: list[str],
                 v_slip_names: list[str], slipping_names: list[str]) -> dict[str, Any]:
    """Per foot (the contract's order): the distance slid (m, the slip speed integrated over
    the samples in which the foot slipped) and the share of its contact samples in which it
    slipped."""
    dt = np.diff(t, prepend=t[0])
    distance, share = [], []
    for leg in range(len(slipping_names)):
        slipping = np.asarray(r[slipping_names[leg]]) != 0
        speed = np.sqrt(sum(np.asarray(r[v_slip_names[3 * leg + k]]) ** 2 for k in range(3)))
        contact = np.asarray(r[contact_names[leg]]) != 0
        distance.append(float(np.sum(speed * dt * slipping)))
        share.append(float(slipping.sum() / max(1, contact.sum())))
    return {"slip_distance": distance, "slip_share": share}
