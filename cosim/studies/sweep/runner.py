"""Running a sweep on Dask (:func:`run_sweep`): the cluster, the tasks, the results table.

Every evaluation is an independent co-simulation in a Dask worker process (our FMUs are
Python and need a process each): by default a ``LocalCluster`` on loopback with one
single-threaded worker process per core; ``scheduler`` names an existing cluster (its workers
must see the same FMU paths and have this package installed).
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import sys
import time as _time
from pathlib import Path
from typing import Any

from dask.distributed import Client, LocalCluster, as_completed
from distributed.diagnostics.plugin import WorkerPlugin
from quadcosim.cosim.config.load import load_system
from quadcosim.cosim.config.sweep import SweepSpec
from quadcosim.cosim.fmi.fmu_file import extract_cached
from quadcosim.cosim.paths import results_dir
from quadcosim.cosim.studies.sweep.evaluate import evaluate_point, make_task, task_base
from quadcosim.cosim.studies.sweep.search import grid_points, random_points, refine
from quadcosim.cosim.studies.sweep.store import RESULTS_FILE, end_line, point_key, read_results
from quadcosim.cosim.studies.sweep.summary import SweepSummary, better
from quadcosim.cosim.viz.progress import ProgressBar

log = logging.getLogger(__name__)

#: the local cluster's HTTP server (dashboard, health) on a free loopback port
LOCAL_DASHBOARD = "127.0.0.1:0"


class _Runner:
    """Submits tasks to the Dask client, appends finished records, keeps the summary."""

    def __init__(self, spec: SweepSpec, out: Path, client: Client,
                 bar: ProgressBar | None) -> None:
        self.spec, self.client, self.bar = spec, client, bar
        out.mkdir(parents=True, exist_ok=True)
        self.path = out / RESULTS_FILE
        self.base = task_base(spec)
        self.done = read_results(self.path, self.base["signature"])
        self.summary = SweepSummary(self.path)
        for rec in self.done.values():
            if better(rec, self.summary.best):
                self.summary.best = rec
        self.total = 0
        self.finished = 0

    def evaluate(self, points: list[dict[str, float]]) -> list[dict[str, Any] | None]:
        """Records of ``points`` (in order): from the table, or evaluated now in parallel."""
        keys = [point_key(p) for p in points]
        todo: dict[str, dict[str, float]] = {}
        for k, p in zip(keys, points, strict=True):
            if k in self.done:
                self.summary.skipped += 1
            elif k not in todo:
                todo[k] = p
        self.total += len(points)
        self.finished += len(points) - len(todo)
        self._show()
        futures = [self.client.submit(evaluate_point, make_task(self.base, k, p),
                                      key=f"qc-sweep-{self.base['signature']}-"
                                          f"{hashlib.sha1(k.encode()).hexdigest()[:12]}",
                                      pure=False)
                   for k, p in todo.items()]
        end_line(self.path)
        with open(self.path, "a", encoding="utf-8") as f:
            for fut in as_completed(futures):
                rec = fut.result()
                f.write(json.dumps(rec) + "\n")
                f.flush()
                self._count(rec)
                self.finished += 1
                self._show()
        return [self.done.get(k) for k in keys]

    def _show(self) -> None:
        """Tasks done of those proposed so far, infeasible ones and the best objective."""
        if self.bar is None:
            return
        s = self.summary
        best = (f" best {s.best['objective']:.4g}"
                if s.best and s.best.get("objective") is not None else "")
        self.bar.update(self.finished / self.total if self.total else 1.0,
                        f"{self.finished}/{self.total}  {s.infeasible} infeasible{best}")

    def _count(self, rec: dict[str, Any]) -> None:
        s = self.summary
        s.evaluated += 1
        s.records.append(rec)
        if rec["status"] == "infeasible":
            s.infeasible += 1
        elif rec["status"] == "error":
            s.errors += 1
            log.error("point %s: %s", rec["key"], rec["reason"])
        if rec["status"] in ("ok", "infeasible"):
            self.done[rec["key"]] = rec
        if better(rec, s.best):
            s.best = rec


class HardExitPlugin(WorkerPlugin):
    """Ends a local-cluster worker process with ``os._exit(0)`` once the worker has closed.

    At interpreter exit of a worker process that had run our FMUs, glibc could abort
    ("free(): corrupted unsorted chunks") while the FMU libraries were torn down, after every
    result had been returned. Only workers of the cluster :func:`run_sweep` starts get this
    plugin.
    """

    name = "quadcosim-hard-exit"

    def setup(self, worker) -> None:
        """Nothing to do when the worker starts."""

    def teardown(self, worker) -> None:
        logging.shutdown()
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(0)


def _extract_fmus(spec: SweepSpec) -> None:
    """Unpack the system's FMUs into their cache before the workers start using them.

    Workers that find a new FMU unextracted at the same moment race in
    :func:`cosim.fmi.fmu_file.extract_cached` (one removes the folder the other has just completed
    and is loading from); extracting once here avoids that on the local machine.
    """
    for unit in load_system(spec.system).units.values():
        extract_cached(unit.fmu)


def default_out_dir(spec: SweepSpec) -> Path:
    """``results/sweeps/<sweep name>``: the same sweep resumes in the same folder."""
    return results_dir() / "sweeps" / spec.name


def run_sweep(spec: SweepSpec, out: Path | None = None, scheduler: str | None = None,
              workers: int | None = None, progress: bool = False) -> SweepSummary:
    """Run (or resume) a sweep on Dask.

    Parameters
    ----------
    spec : SweepSpec
        A checked sweep (:func:`~cosim.studies.sweep.spec.load_sweep`).
    out : Path, optional
        Folder of ``results.jsonl`` (default :func:`default_out_dir`).
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:8786``); default: a
        ``LocalCluster`` on 127.0.0.1 with ``workers`` processes of one thread.
    workers : int, optional
        Worker processes of the local cluster (default: the machine's cores).
    progress : bool
        Draw a progress line on stderr.

    Returns
    -------
    SweepSummary
    """
    if not log.isEnabledFor(logging.INFO):  # Dask logs every worker start and stop at INFO
        logging.getLogger("distributed").setLevel(logging.WARNING)
    out = Path(out) if out else default_out_dir(spec)
    bar = ProgressBar() if progress else None
    cluster = None
    t0 = _time.perf_counter()
    if scheduler:
        client = Client(scheduler)
    else:
        n = workers or os.cpu_count() or 1
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=LOCAL_DASHBOARD)
        client = Client(cluster)
        client.register_plugin(HardExitPlugin())
    try:
        n_workers = len(client.scheduler_info().get("workers", {}))
        _extract_fmus(spec)
        runner = _Runner(spec, out, client, bar)
        t_start = _time.perf_counter()
        if spec.method == "grid":
            runner.evaluate(grid_points(spec))
        elif spec.method == "random":
            runner.evaluate(random_points(spec))
        elif spec.method == "points":
            runner.evaluate(spec.points)
        else:
            refine(spec, runner.evaluate)
        summary = runner.summary
        summary.wall_time = _time.perf_counter() - t_start
        summary.workers = n_workers
    finally:
        if bar is not None:
            bar.done()
        client.close()
        if cluster is not None:
            cluster.close()
    log.info("sweep %s: %d evaluated, %d skipped, %.1f s (+%.1f s cluster start)", spec.name,
             summary.evaluated, summary.skipped, summary.wall_time,
             t_start - t0)
    return summary
