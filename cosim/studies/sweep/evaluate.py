"""One evaluation of a sweep point (:func:`evaluate_point`), in a Dask worker process.

A task is a plain dict (:func:`make_task`) so that it pickles small. Every metric group runs a
fresh co-simulation with the point's gains: the return-map analysis for the spectral radii,
one scenario run per ``scenario:`` name. A point is **infeasible** when the robot falls or
does not trot (no periodic orbit, so no return map), or a scenario target never recovers; its
record says why. An exception is recorded as an ``error`` (and retried on resume).
"""

from __future__ import annotations

import dataclasses
import logging
import os
import socket
import tempfile
import time as _time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from quadcosim.cosim.config.load import load_system
from quadcosim.cosim.config.scenario import load_scenario
from quadcosim.cosim.config.sweep import SweepSpec, round_value
from quadcosim.cosim.config.system import SystemConfig
from quadcosim.cosim.run.runner import RunFailedError, RunRequest, run
from quadcosim.cosim.studies.returnmap import analyze, select_gain_set
from quadcosim.cosim.studies.sweep.spec import RETURNMAP_METRICS, SCENARIO_PREFIX, returnmap_options

log = logging.getLogger(__name__)


def task_base(spec: SweepSpec) -> dict[str, Any]:
    """What every task of ``spec`` shares (see :func:`evaluate_point`)."""
    return {"system": spec.system, "gain_set": spec.gain_set, "fixed": spec.fixed,
            "targets": {p.name: p.target for p in spec.parameters}, "metrics": spec.metrics,
            "objective": spec.objective, "returnmap": spec.returnmap,
            "signature": spec.signature()}


def make_task(base: Mapping[str, Any], key: str, params: Mapping[str, float]) -> dict[str, Any]:
    """The task of one point: ``base`` plus its key and its rounded parameter values."""
    return {**base, "key": key, "params": {n: round_value(v) for n, v in params.items()}}


def evaluate_point(task: Mapping[str, Any]) -> dict[str, Any]:
    """One evaluation: a fresh co-simulation per metric group.

    Parameters
    ----------
    task : mapping
        ``system``, ``gain_set``, ``fixed``, ``targets`` (name -> UNIT.VARIABLE), ``params``
        (name -> value), ``metrics``, ``objective``, ``returnmap``, ``key``, ``signature``.

    Returns
    -------
    dict
        The record: ``status`` (``ok``, ``infeasible`` or ``error``), ``objective``, every
        metric, ``reason``, ``wall_time`` and ``cpu_time`` (s, of the worker process),
        ``worker`` (host:pid).
    """
    t0, cpu0 = _time.perf_counter(), _time.process_time()
    rec: dict[str, Any] = {"key": task["key"], "signature": task["signature"],
                           "params": dict(task["params"]), "status": "ok", "objective": None,
                           "metrics": {}, "reason": "", "worker": f"{socket.gethostname()}:"
                           f"{os.getpid()}"}
    try:
        metrics = list(task["metrics"])
        if any(m in RETURNMAP_METRICS for m in metrics):
            _returnmap_metrics(task, rec)
        if rec["status"] == "ok":  # no scenario runs for a point that does not even trot
            for m in metrics:
                if m.startswith(SCENARIO_PREFIX):
                    _scenario_metric(task, m, rec)
        value = rec["metrics"].get(task["objective"])
        if rec["status"] == "ok":
            rec["objective"] = value
    except Exception as exc:  # recorded, and retried on resume
        log.exception("evaluation %s failed", task["key"])
        rec.update(status="error", reason=f"{type(exc).__name__}: {exc}")
    rec["wall_time"] = _time.perf_counter() - t0
    rec["cpu_time"] = _time.process_time() - cpu0  # wall > cpu: the core was shared
    rec["finished"] = _time.strftime("%Y-%m-%dT%H:%M:%S")
    return rec


def _system_for(task: Mapping[str, Any]) -> SystemConfig:
    """The task's system with its gain set, fixed values and parameter values."""
    system = load_system(task["system"])
    if system.unit_with_role("controller") is not None:
        select_gain_set(system, task["gain_set"], "sweep gain_set")
    for target, value in task["fixed"].items():
        system.set_start(target, value, "sweep [set]")
    for name, value in task["params"].items():
        system.set_start(task["targets"][name], value, "sweep parameter")
    return system


def _returnmap_metrics(task: Mapping[str, Any], rec: dict[str, Any]) -> None:
    opts = returnmap_options(task["returnmap"], "sweep")
    if "spectral_radius_full" not in task["metrics"]:
        opts = dataclasses.replace(opts, markov_strides=0)
    res = analyze(_system_for(task), opts)
    rec["sim_time"] = res.sim_time
    if res.status != "ok":
        rec.update(status="infeasible", reason=res.reason)
        return
    rec["metrics"]["spectral_radius"] = res.spectral_radius
    rec["eigenvalues"] = [[float(z.real), float(z.imag)] for z in res.eigenvalues]
    if res.realization is not None:
        rec["metrics"]["spectral_radius_full"] = res.spectral_radius_full
        rec["eigenvalues_full"] = [[float(z.real), float(z.imag)]
                                   for z in res.realization.eigenvalues]
    rec["periodic"] = res.periodic


def _scenario_metric(task: Mapping[str, Any], metric: str, rec: dict[str, Any]) -> None:
    """``metric`` = ``scenario:A+B+...``: the sum of each scenario's target values."""
    total, failed = 0.0, []
    for name in metric[len(SCENARIO_PREFIX):].split("+"):
        key = f"{SCENARIO_PREFIX}{name}"
        if key not in rec["metrics"] and name not in rec.get("scenario_failures", {}):
            value, why = _run_scenario(task, name, rec)
            if value is None:
                rec.setdefault("scenario_failures", {})[name] = why
            else:
                rec["metrics"][key] = value
        if key in rec["metrics"]:
            total += rec["metrics"][key]
        else:
            failed.append(f"{name}: {rec['scenario_failures'][name]}")
    if failed:  # every scenario ran; the point is infeasible if any failed
        rec.update(status="infeasible", reason="; ".join(failed))
    else:
        rec["metrics"][metric] = total


def _run_scenario(task: Mapping[str, Any], name: str,
                  rec: dict[str, Any]) -> tuple[float | None, str]:
    """Run scenario ``name`` with the point's gains: ``(sum of its target values, "")``, or
    ``(None, why)`` when the robot fell or a target never recovered."""
    sc = load_scenario(name)
    with tempfile.TemporaryDirectory(prefix="qc-sweep-") as tmp:
        try:
            res = run(RunRequest(system=_system_for(task), scenario=sc, out_dir=Path(tmp),
                                 plots=False))
        except RunFailedError as exc:
            return None, str(exc)
    s = res.summary
    rec["sim_time"] = rec.get("sim_time", 0.0) + float(s["end_time"])
    if s.get("fell"):
        return None, f"fell at t = {s['fall']['time']:.3f} s"
    targets = s.get("metrics", {}).get("targets") or {}
    total, why = 0.0, ""
    for t in targets.get("targets", []):
        if t.get("kind") == "no_fall":
            continue
        rec.setdefault("targets", {})[f"{name}: {t['name']}"] = {
            "value": t.get("value"), "met": bool(t.get("met")), "target": t.get("target")}
        if t.get("value") is None:
            why = why or (f"target {t['name']!r}: "
                          f"{t.get('shown') or t.get('error') or 'not reached'}")
        else:
            total += float(t["value"])
    rec.setdefault("targets_met", {})[name] = bool(targets.get("all_met"))
    return (None, why) if why else (total, "")
