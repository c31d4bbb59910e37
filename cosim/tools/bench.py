"""``quadcosim bench``: real-time factor and per-step cost of the plant and the co-simulation.

Each (job, variant) pair simulates ``sim_time`` seconds at the communication step ``h`` and is
repeated ``runs`` times in a fresh process after one short warm-up run; the report gives the
median, min and max real-time factor (RTF = simulated seconds per wall-clock second of the
stepping loop; the ``user`` variant: of the whole run) and where the time of one step goes
(median over the runs, microseconds); each RTF also normalized to a machine whose Exudyn tree
step takes 40 us (:attr:`BenchResult.rtf_normalized`, from the tree baseline measured before
and after the variant in its process).

Jobs
----
``stand``  joint PD holding the nominal stand (the StandPD law).
``trot``   the Raibert controller trotting in place.

Variants
--------
``core``   plain cores in one Python loop: :class:`plant.quadruped.model.QuadrupedPlant` and the
           controller's C law through its binding (:mod:`controller.c.binding`: the same C code
           the controller FMU runs in its C shell, one ctypes call per sample), with the
           co-simulation's one-step delay; no FMI.
``fmu``    the plant FMU through FMPy (``getReal``/``setReal``/``doStep``), the C law through
           its binding in the loop.
``user``   ``quadcosim run`` as users run it (:func:`bench_user`): results.csv and the metrics,
           timed over the whole run, not only its stepping loop.
``full``   plant and controller FMUs through the master (:mod:`cosim.master.core`), recording every
           step to ``results.csv`` as ``quadcosim run`` does (``full-npy``: to ``results.npy``;
           ``full-norecord``: without recording).

The report ends with what the FMI and the master cost: per job, FMI get/set per step (every
``fmi2Get*``/``fmi2Set*`` call of a step, summed) and the co-simulation overhead, the full
variant's us/step minus the core variant's, as a share of the core's.

In the same run: the accuracy guard (:mod:`cosim.tools.accuracy_guard`: body height of a 2 s
drop-and-stand and of a trot at the default inner step against a reference with a 20x finer
inner step), the cost of one step of the plant's
parts (Exudyn's tree RK4 step with a null force function, the contact kernel) beside that of
the Raibert law in C (in one C loop, ``qc_law_run``, and through the binding), and how the cost
grows (RTF against the stop time and against the number of parallel runs). Numbers depend on the
machine; the report says which one.

Imports: the plant package (``plant.*``) is imported inside the functions that use it, never at
the top. Each variant runs in a fresh process that imports this module first; a top-level import
would bind ``plant`` to the repository's sources there, and the plant FMU (a Python FMU that
ships its own ``plant``) loaded later in that process would then run those instead of its own
modules. The controller is no such case: its FMUs hold no Python, and :mod:`controller.c.binding`
loads the same C library for every variant (imported where used as well, which keeps the
workers' start-up light).
"""

from __future__ import annotations

import json
import math
import multiprocessing as mp
import os
import platform
import statistics
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import fmpy
import numpy as np
from quadcosim.cosim.config.load import load_system
from quadcosim.cosim.export.builder import FMU_SPECS, build_fmu
from quadcosim.cosim.fmi.port import Port
from quadcosim.cosim.fmi.unit import Unit
from quadcosim.cosim.run.runner import RunRequest, run
from quadcosim.params.contract import CONTACT_NAMES, DQ_NAMES, Q_NAMES, T_NAMES

from quadcosim import params

#: command of the trot job: in place (vx, vy in the heading frame, m/s; yaw, rad)
TROT_COMMAND = (0.0, 0.0, 0.0)
#: the tree step (us) RTFs are normalized to: the machine the speed goals were set on
NORMAL_TREE_US = 40.0


@dataclass
class BenchResult:
    """Timing of one (job, variant)."""

    variant: str
    job: str
    sim_time: float
    step: float
    runs: int
    rtf: list[float]
    cost_us: dict[str, float] = field(default_factory=dict)
    #: how the controller ran: "C binding (LIBRARY)" in the core variants, "C FMU (FMU)" in
    #: the full ones
    controller: str = ""
    #: machine speed when this variant ran, before and after it: :func:`reference_loop` (ns)
    baseline_ns: tuple[float, float] = (0.0, 0.0)
    #: and :func:`bench_tree_only`, Exudyn's tree RK4 step with a null force function (us)
    baseline_tree_us: tuple[float, float] = (0.0, 0.0)

    @property
    def rtf_median(self) -> float:
        return statistics.median(self.rtf)

    @property
    def rtf_normalized(self) -> float:
        """The median RTF scaled to a machine whose tree step (:func:`bench_tree_only`)
        takes :data:`NORMAL_TREE_US`: RTF x (mean of the baselines before and after) / 40."""
        tree = sum(self.baseline_tree_us) / 2
        return self.rtf_median * tree / NORMAL_TREE_US if tree > 0 else math.nan

    def line(self) -> str:
        cost = ", ".join(f"{k} {v:.1f}" for k, v in self.cost_us.items())
        kind = self.controller.split(" ", 1)[0]
        return (f"{self.variant:13s} {self.job:5s} RTF {self.rtf_median:6.2f} "
                f"({self.rtf_normalized:.2f} at a {NORMAL_TREE_US:g} us tree step; "
                f"min {min(self.rtf):.2f}, max {max(self.rtf):.2f}, n={self.runs}, "
                f"controller {kind}, baseline loop {self.baseline_ns[0]:.0f}/"
                f"{self.baseline_ns[1]:.0f} ns, tree {self.baseline_tree_us[0]:.0f}/"
                f"{self.baseline_tree_us[1]:.0f} us)  us/step: {cost}")


def machine() -> dict[str, str]:
    """What the numbers were measured on."""
    from quadcosim.plant.exudyn_module import (  # lazy: see "Imports" above
        compiled_module_name,
        exudyn,
    )

    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": str(os.cpu_count()), "python": platform.python_version(),
            "exudyn": f"{exudyn().__version__} ({compiled_module_name()})",
            "fmpy": fmpy.__version__, "numpy": np.__version__}


# ----------------------------------------------------------------------------- cores
def load_mech(overrides: dict | None = None):
    """The plant's mechanical parameters (with ``overrides``, e.g. ``{"integrator.inner_step":
    1e-4}``)."""
    from quadcosim.plant.quadruped.params import load_mech  # lazy: see "Imports" above

    mech = load_mech()
    return params.replace(mech, overrides) if overrides else mech


def make_plant(mech=None):
    """A plant core (default parameters unless ``mech``)."""
    from quadcosim.plant.quadruped.model import QuadrupedPlant  # lazy: see "Imports" above

    return QuadrupedPlant(mech if mech is not None else load_mech())


def make_controller(job: str):
    """The job's controller law in C (through the binding), reset at the nominal state."""
    from quadcosim.controller import params as cp  # lazy: see "Imports" above
    from quadcosim.controller.c import binding

    q0 = np.array(load_mech().initial.q)
    if job == "stand":
        ctrl = binding.StandPD(cp.load_standpd())
    else:
        ctrl = binding.RaibertController(cp.load_raibert())
    ctrl.reset(0.0, q0, np.zeros(18))
    return ctrl


# ----------------------------------------------------------------------------- variants
def bench_core(job: str, sim_time: float, h: float) -> tuple[float, dict[str, float]]:
    """Plant core + controller core; returns (loop wall time s, us/step breakdown)."""
    plant = make_plant()
    ctrl = make_controller(job)
    n = round(sim_time / h)
    torque = np.zeros(12)
    t_ctrl = t_plant = 0.0
    clock = time.perf_counter
    t0 = clock()
    for k in range(n):
        a = clock()
        q, dq, contact = plant.q, plant.dq, plant.contact
        plant.set_torques(torque)
        plant.step(h)
        b = clock()
        torque = ctrl.step(k * h, q, dq, contact, TROT_COMMAND)  # acts one step later
        t_plant += b - a
        t_ctrl += clock() - b
    wall = clock() - t0
    return wall, {"plant": 1e6 * t_plant / n, "controller": 1e6 * t_ctrl / n,
                  "loop": 1e6 * (wall - t_plant - t_ctrl) / n}


def bench_contact_kernel() -> float:
    """Cost of one evaluation of the contact kernel (us), the call the plant makes at each of
    the 4 RK4 stages of a step, at the nominal standing state."""
    from quadcosim.plant.quadruped import contact as kc  # lazy: see "Imports" above

    plant = make_plant()
    args = (np.asarray(plant._qt), np.asarray(plant._qt_t), plant._par, plant._inp,
            plant._anchors, plant._anchored, plant._out)
    kc.packed_forces(*args)
    n = 20000
    t0 = time.perf_counter()
    for _ in range(n):
        kc.packed_forces(*args)
    return 1e6 * (time.perf_counter() - t0) / n


def bench_tree_only(h: float, steps: int = 2000) -> float:
    """Cost of an RK4 step of the kinematic tree with a force function that returns zeros
    (us): the part of a plant step that is Exudyn's dynamics and its user-function calls."""
    plant = make_plant()
    zeros = np.zeros(18)
    plant._mbs.SetObjectParameter(plant._tree, "forceUserFunction",
                                  lambda mbs, t, i, q, q_t: zeros)
    plant.step(h)
    t0 = time.perf_counter()
    for _ in range(steps):
        plant.step(h)
    return 1e6 * (time.perf_counter() - t0) / steps


def bench_fmu(job: str, sim_time: float, h: float) -> tuple[float, dict[str, float]]:
    """Plant FMU through FMPy + controller core in the loop."""
    unit = Unit("plant", build_fmu(FMU_SPECS["plant"]), role="plant")
    unit.instantiate()
    unit.setup_experiment(0.0, None)
    unit.enter_initialization_mode()
    unit.exit_initialization_mode()
    out = Port(unit, "Real", Q_NAMES + DQ_NAMES, "out")
    cont = Port(unit, "Boolean", CONTACT_NAMES, "out")
    tin = Port(unit, "Real", T_NAMES, "in")
    ctrl = make_controller(job)
    n = round(sim_time / h)
    t_io = t_ctrl = 0.0
    clock = time.perf_counter
    t0 = clock()
    try:
        for k in range(n):
            a = clock()
            out.get()
            cont.get()
            q, dq = out.values[:18].copy(), out.values[18:].copy()
            contact = cont.values.copy()
            b = clock()
            unit.do_step(k * h, h)
            c = clock()
            tin.values[:] = ctrl.step(k * h, q, dq, contact, TROT_COMMAND)
            d = clock()
            tin.set()
            t_io += (b - a) + (clock() - d)
            t_ctrl += d - c
    finally:
        wall = clock() - t0
        unit.close()
    return wall, {"plant doStep": 1e6 * unit.stats.do_step / n, "get/set": 1e6 * t_io / n,
                  "controller": 1e6 * t_ctrl / n,
                  "loop": 1e6 * (wall - unit.stats.do_step - t_io - t_ctrl) / n}


def _bench_full(job: str, sim_time: float, h: float, record: bool,
                fmt: str = "csv") -> tuple[float, dict]:
    """Both FMUs through the master (``quadcosim run`` without figures) in a scratch folder."""
    for name in ("plant", "standpd" if job == "stand" else "raibert"):  # built if stale
        build_fmu(FMU_SPECS[name])
    system = load_system("stand" if job == "stand" else "trot")
    system.output_format = fmt
    if not record:
        system.output_interval = max(1, round(sim_time / h))
    with tempfile.TemporaryDirectory(prefix="quadcosim_bench_") as tmp:
        result = run(RunRequest(system=system, stop_time=sim_time, step=h,
                                out_dir=Path(tmp) / "run", plots=False))
    s = result.summary
    if s["status"] != "completed" or s.get("fell"):
        raise RuntimeError(f"bench job {job!r} did not complete: {s['status']}")
    timing = {k: v for k, v in s["timing_us_per_step"].items() if k != "total"}
    return s["loop_wall_time"], timing


def bench_full(job: str, sim_time: float, h: float) -> tuple[float, dict[str, float]]:
    """Both FMUs through the master, every step recorded to results.csv."""
    return _bench_full(job, sim_time, h, record=True)


def bench_full_norecord(job: str, sim_time: float, h: float) -> tuple[float, dict[str, float]]:
    """Both FMUs through the master, recording only the first and last step."""
    return _bench_full(job, sim_time, h, record=False)


def bench_full_npy(job: str, sim_time: float, h: float) -> tuple[float, dict[str, float]]:
    """Both FMUs through the master, every step recorded to results.npy."""
    return _bench_full(job, sim_time, h, record=True, fmt="npy")


def bench_user(job: str, sim_time: float, h: float) -> tuple[float, dict[str, float]]:
    """``quadcosim run`` as users run it (``--no-plots``): results.csv, the metrics, the
    summary; the wall time is the whole run (check, instantiation and initialization, the
    loop, the results writer's last blocks, the metrics), not only the loop's.

    Per step (us): the units' FMI calls as the master times them (``plant.doStep``,
    ``controller.doStep``, ``exchange``: every get and set summed), ``record`` (the stepping
    thread's share of the recording: copying a row into its block, handing full blocks to the
    writer thread), ``master`` (the rest of the loop), ``metrics`` (computed from the rows the
    recorder kept) and ``setup and close`` (everything else: loading and initializing the
    FMUs, waiting for the writer, freeing the instances), spread over the steps."""
    from quadcosim.cosim.run import runner

    for name in ("plant", "standpd" if job == "stand" else "raibert"):  # built if stale
        build_fmu(FMU_SPECS[name])
    system = load_system("stand" if job == "stand" else "trot")
    spent = {"post": 0.0}
    post = runner._post

    def timed_post(*args, **kwargs) -> None:  # the metrics' time, measured where they run
        t0 = time.perf_counter()
        post(*args, **kwargs)
        spent["post"] += time.perf_counter() - t0

    runner._post = timed_post
    try:
        with tempfile.TemporaryDirectory(prefix="quadcosim_bench_") as tmp:
            t0 = time.perf_counter()
            result = runner.run(RunRequest(system=system, stop_time=sim_time, step=h,
                                           out_dir=Path(tmp) / "run", plots=False))
            wall = time.perf_counter() - t0
    finally:
        runner._post = post
    s = result.summary
    if s["status"] != "completed" or s.get("fell"):
        raise RuntimeError(f"bench job {job!r} did not complete: {s['status']}")
    if not s.get("metrics"):
        raise RuntimeError(f"bench job {job!r}: no metrics in the summary")
    timing = s["timing_us_per_step"]
    n = s["steps"]
    exchange = sum(v for k, v in timing.items() if k.endswith((".get", ".set")))
    cost = {k: v for k, v in timing.items() if k.endswith(".doStep")}
    cost |= {"exchange": exchange, "record": timing["record"], "master": timing["master"],
             "metrics": 1e6 * spent["post"] / n,
             "setup and close": 1e6 * (wall - s["loop_wall_time"] - spent["post"]) / n}
    return wall, cost


#: variant name -> one-run function (job, sim_time, h) -> (wall s, us/step breakdown)
VARIANTS: dict[str, Callable[[str, float, float], tuple[float, dict[str, float]]]] = {
    "core": bench_core,
    "user": bench_user,
    "fmu": bench_fmu,
    "full": bench_full,
    "full-npy": bench_full_npy,
    "full-norecord": bench_full_norecord,
}
JOBS = ("stand", "trot")


def _controller_build(job: str, variant: str) -> str:
    """How a variant ran the job's controller: its C law through the binding (the library's
    path) or the C controller FMU (its path)."""
    if variant.startswith("full") or variant == "user":
        system = load_system("stand" if job == "stand" else "trot")
        return f"C FMU ({system.unit_with_role('controller').fmu})"
    from quadcosim.controller.c import binding

    return f"C binding ({binding.library().path})"


def reference_loop(n: int = 200_000, repeats: int = 5) -> float:
    """A machine baseline: ns per iteration of a fixed plain-Python float loop (best of
    ``repeats``). Measured before and after each variant, in its process, with
    :func:`bench_tree_only` (which also feels memory and cache contention, which this loop
    does not), it tells whether the machine ran at the same speed for all variants: shared
    VMs drift by tens of percent within minutes."""
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        acc, x = 0.0, 1.0
        for _ in range(n):
            acc += x * 0.5
            x = -x
        best = min(best, time.perf_counter() - t0)
    return 1e9 * best / n


def _variant_worker(name: str, job: str, sim_time: float, h: float, runs: int) -> BenchResult:
    VARIANTS[name](job, 0.5, h)  # warm-up: numba compile, FMU extraction, imports
    before, tree_before = reference_loop(), bench_tree_only(h, 500)
    walls, costs = [], []
    for _ in range(runs):
        wall, cost = VARIANTS[name](job, sim_time, h)
        walls.append(wall)
        costs.append(cost)
    cost = {k: statistics.median(c[k] for c in costs) for k in costs[0]}
    return BenchResult(variant=name, job=job, sim_time=sim_time, step=h, runs=runs,
                       rtf=[sim_time / w for w in walls], cost_us=cost,
                       controller=_controller_build(job, name),
                       baseline_ns=(before, reference_loop()),
                       baseline_tree_us=(tree_before, bench_tree_only(h, 500)))


def run_bench(variants: list[str], jobs: tuple[str, ...] | list[str] = JOBS,
              sim_time: float = 10.0, h: float = 1e-3, runs: int = 5) -> list[BenchResult]:
    """Time every (job, variant) ``runs`` times, after a 0.5 s warm-up run of each.

    Each (job, variant) runs in a fresh process, one after the other: in-process Python FMUs
    share the interpreter's modules, so a variant that imported the repository's ``plant``
    would otherwise hand it to the next one's plant FMU instead of the FMU's own modules, and no
    variant inherits another's warm caches.
    """
    ctx = mp.get_context("spawn")
    results = []
    for job in jobs:
        for name in variants:
            with ctx.Pool(1) as pool:
                results.append(pool.apply(_variant_worker, (name, job, sim_time, h, runs)))
    return results


def bench_c_raibert_step(h: float = 1e-3, seconds: float = 1.0,
                         repeats: int = 5) -> dict[str, float]:
    """Cost of one step of the Raibert law in C (us): a trot in place of ``seconds`` (plant core
    and the law, one-step delay) is recorded, then the law is stepped through those inputs again
    from the same reset, in one C loop (:func:`controller.c.binding.run`, the cost the C FMU
    pays per sample) and through the binding's ``step`` (one ctypes call per sample, the
    ``core`` variant's controller); best of ``repeats`` each."""
    from quadcosim.controller.c import binding

    plant = make_plant()
    ctrl = make_controller("trot")
    n = round(seconds / h)
    t = h * np.arange(n)
    qs, dqs, cs = np.zeros((n, 18)), np.zeros((n, 18)), np.zeros((n, 4), dtype=bool)
    command = np.tile(TROT_COMMAND, (n, 1))
    torque = np.zeros(12)
    for k in range(n):
        qs[k], dqs[k], cs[k] = plant.q, plant.dq, plant.contact
        plant.set_torques(torque)
        plant.step(h)
        torque = ctrl.step(t[k], qs[k], dqs[k], cs[k], TROT_COMMAND)
    loop, calls = math.inf, math.inf
    for _ in range(repeats):
        law = make_controller("trot")
        t0 = time.perf_counter()
        binding.run(law, t, qs, dqs, cs, command)
        loop = min(loop, time.perf_counter() - t0)
        law = make_controller("trot")
        t0 = time.perf_counter()
        for k in range(n):
            law.step(t[k], qs[k], dqs[k], cs[k], TROT_COMMAND)
        calls = min(calls, time.perf_counter() - t0)
    return {"Raibert step in C (qc_law_run)": 1e6 * loop / n,
            "Raibert step through the ctypes binding": 1e6 * calls / n}


def plant_breakdown(h: float = 1e-3) -> dict[str, float]:
    """Where a step goes (us): Exudyn's tree (with a null force function) and our contact
    kernel for the plant, and beside them the Raibert law's step in C
    (:func:`bench_c_raibert_step`)."""
    kernel = bench_contact_kernel()
    return {"tree RK4 step with null force function": bench_tree_only(h),
            "contact kernel, 4 calls": 4 * kernel, **bench_c_raibert_step(h)}


def _stop_time_worker(job: str, h: float) -> dict[str, float]:
    bench_full(job, 0.5, h)  # warm-up
    by_time = {}
    for stop in (2.0, 5.0, 10.0, 20.0):
        wall, _ = bench_full(job, stop, h)
        by_time[f"{stop:g} s"] = stop / wall
    return by_time


def _parallel_worker(args: tuple[str, float, float]) -> float:
    job, sim_time, h = args
    wall, _ = bench_core(job, sim_time, h)
    return sim_time / wall


def scaling(h: float = 1e-3, job: str = "trot") -> dict[str, dict[str, float]]:
    """RTF of the full co-simulation against the stop time, and of the core variant against
    the number of parallel runs (processes) on this machine."""
    ctx = mp.get_context("spawn")
    with ctx.Pool(1) as pool:  # a fresh process: the plant FMU's own modules
        by_time = pool.apply(_stop_time_worker, (job, h))
    by_procs = {}
    for n in sorted({1, 2, os.cpu_count() or 1}):
        with ctx.Pool(n) as pool:
            pool.map(_parallel_worker, [(job, 0.3, h)] * n)  # warm-up in each worker
            rtfs = pool.map(_parallel_worker, [(job, 5.0, h)] * n)
        by_procs[f"{n} parallel"] = statistics.median(rtfs)
    return {"rtf_vs_stop_time (full)": by_time, "rtf_per_run_vs_parallel_runs (core)": by_procs}


def fmi_costs(results: list[BenchResult]) -> dict[str, dict[str, float]]:
    """Per job with a ``full`` result: FMI get/set us per step (all units' calls summed) and,
    with a ``core`` result too, the co-simulation overhead (full minus core us/step, and as
    a share of the core)."""
    by = {(r.variant, r.job): r for r in results}
    out: dict[str, dict[str, float]] = {}
    for job in dict.fromkeys(r.job for r in results):
        full = by.get(("full", job))
        if full is None:
            continue
        entry = {"get/set us": sum(v for k, v in full.cost_us.items()
                                   if k.endswith((".get", ".set")))}
        core = by.get(("core", job))
        if core is not None:
            us_full = 1e6 * full.step / full.rtf_median
            us_core = 1e6 * core.step / core.rtf_median
            entry |= {"full us": us_full, "core us": us_core, "overhead us": us_full - us_core,
                      "overhead share": (us_full - us_core) / us_core}
        out[job] = entry
    return out


def report(results: list[BenchResult], extra: dict | None = None, as_json: bool = False) -> str:
    """Human-readable or JSON report, with the machine."""
    extra = extra or {}
    if as_json:
        return json.dumps({"machine": machine(),
                           "results": [asdict(r) | {"rtf_median": r.rtf_median,
                                                    "rtf_normalized": r.rtf_normalized}
                                       for r in results],
                           "fmi_costs": fmi_costs(results), **extra}, indent=2)
    m = machine()
    lines = [f"machine: {m['cpu']} ({m['cores']} cores), Python {m['python']}, "
             f"exudyn {m['exudyn']}, fmpy {m['fmpy']}"]
    lines += [r.line() for r in results]
    for job, c in fmi_costs(results).items():
        line = f"FMI and master, {job}: get/set {c['get/set us']:.1f} us/step"
        if "overhead us" in c:
            line += (f"; co-simulation overhead {c['full us']:.1f} - {c['core us']:.1f} = "
                     f"{c['overhead us']:.1f} us/step ({100 * c['overhead share']:.0f} % of "
                     f"the core)")
        lines.append(line)
    for key, value in extra.items():
        if isinstance(value, dict):
            inner = ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
                              for k, v in value.items())
            lines.append(f"{key}: {inner}")
        else:
            lines.append(f"{key}: {value}")
    return "\n".join(lines)
