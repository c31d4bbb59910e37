"""The ``quadcosim`` sub-commands that build, bench, run and plot: one ``cmd_NAME(args) -> exit
status`` each with the function adding its arguments, registered with ``@command`` in the order
``quadcosim --help`` lists them (then those of :mod:`cosim.cli.fmu_commands` and
:mod:`cosim.cli.system_commands`, in the order :mod:`cosim.cli.main` imports them).

The commands only read their arguments, call the library and print; the work is done in the
layers below (``cosim.run``, ``cosim.fmi``, ``cosim.studies``, ...).
"""

from __future__ import annotations

import argparse
import logging
import sys
from datetime import datetime
from pathlib import Path

from quadcosim.cosim.analysis.scenario_metrics import format_targets
from quadcosim.cosim.cli.common import show_progress
from quadcosim.cosim.cli.registry import UserError, command
from quadcosim.cosim.config.files import parse_set
from quadcosim.cosim.config.load import load_system
from quadcosim.cosim.config.scenario import load_scenario
from quadcosim.cosim.config.system import DEFAULT_SYSTEM, OUTPUT_FORMATS
from quadcosim.cosim.export.builder import FMU_SPECS, CUnitSpec, build_fmu, skipped_platforms
from quadcosim.cosim.fmi.fmu_file import fmu_platforms
from quadcosim.cosim.master.core import DEFAULT_STOP_TIME
from quadcosim.cosim.master.inputs import InputTable
from quadcosim.cosim.master.schemes import SCHEMES
from quadcosim.cosim.paths import default_fmu_dir, results_dir
from quadcosim.cosim.results.reading import read_run
from quadcosim.cosim.run.runner import RunFailedError, RunRequest, run
from quadcosim.cosim.tools import accuracy_guard, bench
from quadcosim.cosim.viz.plots import plot_runs
from quadcosim.cosim.viz.progress import ProgressBar

log = logging.getLogger("quadcosim")


def _setup_build(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=None,
                   help="folder for the FMI 2.0 FMUs (default: build/fmu of the working "
                        "directory)")
    p.add_argument("--out3", type=Path, default=None,
                   help="folder for the same units as FMI 3.0 FMUs (default: build/fmu3 of "
                        "the working directory)")
    p.add_argument("--fmi", choices=("2.0", "3.0", "both"), default="both",
                   help="which FMI versions to build (default: both)")
    p.add_argument("--force", action="store_true", help="rebuild even if up to date")


def _fmu_info(path: Path, kind: str) -> str:
    """``SIZE  PLATFORMS (KIND)`` of a built FMU."""
    platforms, _ = fmu_platforms(path)
    return f"{path.stat().st_size / 1000:.1f} kB  {', '.join(platforms)} ({kind})"


def _skipped_lines(version: str, skipped: list[str]) -> list[str]:
    return [f"FMI {version}: no binary for {line}" for line in skipped]


@command("build", "build all FMUs (plant, controllers) into build/fmu/ (FMI 2.0) and "
         "build/fmu3/ (FMI 3.0)", _setup_build)
def cmd_build(args: argparse.Namespace) -> int:
    """Every FMU of the project, one line each: name, FMI version, path, size, the platforms
    of its binaries and its kind (Python: a Python FMU with our binary; C: a control law in
    C, no Python in the FMU); then each platform the C laws lack here and the Debian package
    that brings its compiler."""
    for version, out in (("2.0", args.out), ("3.0", args.out3)):
        if args.fmi not in (version, "both"):
            continue
        out = out or default_fmu_dir(version)  # under the working directory
        skipped: list[str] = []
        for name, spec in FMU_SPECS.items():
            path = build_fmu(spec, out, force=args.force, fmi_version=version)
            kind = "C" if isinstance(spec, CUnitSpec) else "Python"
            print(f"{name:10s} FMI {version}  {path}  {_fmu_info(path, kind)}")
            skipped += [s for s in skipped_platforms(spec, version) if s not in skipped]
        for line in _skipped_lines(version, skipped):
            print(line)
    return 0


def _setup_build_unit(p: argparse.ArgumentParser) -> None:
    p.add_argument("source", type=Path, metavar="MODULE.py|LAW.c",
                   help="a Python module holding one FMU class (e.g. on fmu_shell.BlockSlave; "
                        "see examples/python_controller/) or a control law in C implementing "
                        "controller/c/qc_law.h (see examples/c_controller/, "
                        "docs/controllers-in-c.md)")
    p.add_argument("--params", type=Path, metavar="FILE.toml",
                   help="the C law's parameter file (default: LAW.toml beside LAW.c)")
    p.add_argument("--out", type=Path, default=Path("build") / "units",
                   help="folder for the FMU (default: build/units)")
    p.add_argument("--fmi", choices=("2.0", "3.0"), default="2.0",
                   help="FMI version (default: 2.0)")
    p.add_argument("--force", action="store_true", help="rebuild even if up to date")


@command("build-unit", "build your own unit (a Python FMU class, or a control law in C) into "
         "an FMU", _setup_build_unit)
def cmd_build_unit(args: argparse.Namespace) -> int:
    """One line ``FMI VERSION  PATH``, then size, platforms and kind; for a C law each
    platform this machine cannot build and the Debian package that brings its compiler."""
    from quadcosim.cosim.export.builder import BuildError, build_unit

    try:
        path = build_unit(args.source, args.out, args.fmi, args.force, args.params)
    except BuildError as exc:
        raise UserError(str(exc)) from None
    c_law = args.source.suffix == ".c"
    print(f"FMI {args.fmi}  {path}")
    print(f"  {_fmu_info(path, 'C' if c_law else 'Python')}")
    if c_law:
        for line in _skipped_lines(args.fmi, skipped_platforms(CUnitSpec(""), args.fmi)):
            print(line)
    return 0


# ------------------------------------------------------------------------------ bench
def _setup_bench(p: argparse.ArgumentParser) -> None:
    p.add_argument("--variant", action="append", choices=tuple(bench.VARIANTS),
                   help="what to time (repeatable; default: all)")
    p.add_argument("--job", action="append", choices=bench.JOBS,
                   help="what to simulate (repeatable; default: both)")
    p.add_argument("--stop-time", type=float, default=10.0, help="simulated seconds per run")
    p.add_argument("--step", type=float, default=1e-3, help="communication step (s)")
    p.add_argument("--runs", type=int, default=5, help="repetitions per variant (>= 1)")
    p.add_argument("--scaling", action="store_true",
                   help="also measure RTF against stop time and number of parallel runs")
    p.add_argument("--no-guard", action="store_true", help="skip the accuracy guard")
    p.add_argument("--json", action="store_true", help="machine-readable output")


@command("bench", "time the plant and the co-simulation (real-time factor, cost per step)",
         _setup_bench)
def cmd_bench(args: argparse.Namespace) -> int:
    if args.runs < 1:
        raise UserError(f"--runs {args.runs}: expected >= 1")
    jobs = args.job or list(bench.JOBS)
    results = bench.run_bench(args.variant or list(bench.VARIANTS), jobs, args.stop_time,
                              args.step, args.runs)
    extra: dict = {"plant step breakdown (us)": bench.plant_breakdown(args.step)}
    guards: dict = {}
    if not args.no_guard:
        guards, entries = accuracy_guard.guard_report(args.step, jobs)
        extra.update(entries)
    if args.scaling:
        extra.update(bench.scaling(args.step))
    print(bench.report(results, extra, as_json=args.json))
    failed = [job for job, g in guards.items() if not g["passed"]]
    if failed:
        print(f"quadcosim bench: accuracy guard FAILED for {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0



# ------------------------------------------------------------------------------ run
def _setup_run(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", metavar="NAME|FILE",
                   help="scenario: a TOML file or a name in params/scenarios/")
    p.add_argument("--system", metavar="NAME|FILE",
                   help=f"system description: a TOML file (e.g. a run's system.toml) or a name "
                        f"in params/systems/ (default: the scenario's, else {DEFAULT_SYSTEM!r})")
    p.add_argument("--controller", type=Path, metavar="FMU",
                   help="replace the controller FMU (it must meet the controller contract)")
    p.add_argument("--plant", type=Path, metavar="FMU", help="replace the plant FMU")
    p.add_argument("--stop-time", type=float, metavar="S", help="stop time (s)")
    p.add_argument("--step", type=float, metavar="H", help="communication step h (s)")
    p.add_argument("--scheme", choices=sorted(SCHEMES), help="coupling scheme (default: the "
                   "system's, normally jacobi)")
    p.add_argument("--out", type=Path, metavar="DIR",
                   help="run folder (default: results/<date>-<time>-<name>)")
    p.add_argument("--set", action="append", default=[], metavar="UNIT.NAME=VALUE",
                   help="start value or parameter, e.g. plant.initial.q[4]=0.1 (repeatable)")
    p.add_argument("--input", type=Path, metavar="FILE.csv",
                   help="input signals for unconnected inputs: 'time' first, then "
                        "UNIT.VARIABLE columns (continuous Reals interpolated linearly, "
                        "others held; see cosim/master/inputs.py)")
    p.add_argument("--format", choices=OUTPUT_FORMATS, dest="output_format",
                   help="results file: csv (results.csv, the default) or npy (results.npy, "
                        "numpy.load reads it; faster to write); default: the system's")
    p.add_argument("--record", action="append", default=[], metavar="[UNIT.]NAME",
                   help="also record this variable, of any causality (locals and parameters "
                        "too): UNIT.NAME, or NAME for every unit that has it; * and ? are "
                        "wildcards, e.g. 'plant.q[*]' (repeatable)")
    p.add_argument("--record-only", action="store_true",
                   help="record only the --record variables (and time), not every output "
                        "and unconnected input")
    p.add_argument("--no-plots", action="store_true", help="do not write figures")
    p.add_argument("--progress", choices=("auto", "always", "never"), default="auto",
                   help="progress bar on stderr (auto: only on a terminal)")


class RunProgress:
    """The run's progress on the command line's bar: ``t = ... s  ...x real time``.

    It follows the runner's protocol: ``set_span(t0, t_end)`` once the master has read the
    experiment, then ``progress(t)`` while stepping. The real-time factor counts from the
    first call, when stepping has begun (not from loading the FMUs).
    """

    def __init__(self, t0: float, t_end: float, bar: ProgressBar | None = None) -> None:
        self.t0, self.t_end = t0, t_end
        self.bar = bar or ProgressBar()
        self._first: tuple[float, float] | None = None  # (t, bar.elapsed) of the first call

    def set_span(self, t0: float, t_end: float) -> None:
        """The experiment the run uses."""
        self.t0, self.t_end = t0, t_end

    def __call__(self, t: float) -> None:
        wall = self.bar.elapsed
        if self._first is None:
            self._first = (t, wall)
        t_first, wall_first = self._first
        rtf = (t - t_first) / max(wall - wall_first, 1e-9)
        span = self.t_end - self.t0
        self.bar.update((t - self.t0) / span if span > 0 else 1.0,
                        f"t = {t:7.3f} s  {rtf:5.2f}x real time")

    def done(self) -> None:
        self.bar.done()


@command("run", "run a co-simulation (default: plant + Raibert controller trotting in "
         "place, 10 s)", _setup_run)
def cmd_run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario) if args.scenario else None
    system = load_system(args.system or (scenario.system if scenario and scenario.system
                                         else DEFAULT_SYSTEM))
    if args.plant:
        system.replace_fmu("plant", args.plant)
    if args.controller:
        system.replace_fmu("controller", args.controller)
    if args.scheme:
        system.scheme = args.scheme
    if args.output_format:
        system.output_format = args.output_format
    system.record += args.record
    if args.record_only:
        if not system.record:
            raise UserError("--record-only needs at least one --record NAME (or record = "
                              "[...] in the system's [output])")
        system.record_default = False
    overrides = dict(parse_set(item, "--set") for item in args.set)  # win over the scenario
    request = RunRequest(system=system, scenario=scenario, stop_time=args.stop_time,
                         step=args.step, out_dir=args.out, plots=not args.no_plots,
                         inputs=InputTable.from_csv(args.input) if args.input else None,
                         overrides=overrides)
    bar = None
    if show_progress(args.progress):
        stop = next((x for x in (args.stop_time, scenario.stop_time if scenario else None,
                                 system.stop_time) if x is not None), DEFAULT_STOP_TIME)
        bar = RunProgress(system.start_time, stop)  # the run sets the span it uses
    try:
        result = run(request, progress=bar)
    except RunFailedError as exc:
        if bar:
            bar.done()
        print(f"quadcosim run: failed: {exc}", file=sys.stderr)
        print(f"run folder: {exc.result.run_dir}")
        return 1
    if bar:
        bar.done()
    s = result.summary
    rtf = s.get("real_time_factor")
    print(f"{s['status']}: t = {s['end_time']:.6g} s of {s['stop_time']:.6g} s, step "
          f"{s['step']:g} s, {s['wall_time']:.2f} s wall"
          + (f", {rtf:.2f}x real time" if rtf else ""))
    if s.get("fell"):
        print(f"the robot fell at t = {s['fall']['time']:.4f} s: {s['fall']['message']}")
    targets = s.get("metrics", {}).get("targets")
    if isinstance(targets, dict) and "targets" in targets:
        print(f"scenario {s.get('scenario')}: targets")
        print(format_targets(targets))
    print(f"results: {result.run_dir}")
    return 130 if s["status"] == "interrupted" else 0


# ------------------------------------------------------------------------------ plot
def _setup_plot(p: argparse.ArgumentParser) -> None:
    p.add_argument("runs", nargs="+", type=Path, metavar="RUN_DIR",
                   help="run folders (several: overlaid)")
    p.add_argument("--out", type=Path, metavar="DIR",
                   help="folder for the figures (default: the run folder, or "
                        "results/compare-<date>-<time> for several runs)")


@command("plot", "figures of one run, or of several runs overlaid", _setup_plot)
def cmd_plot(args: argparse.Namespace) -> int:
    runs = [read_run(p) for p in args.runs]
    out = args.out or (runs[0].path if len(runs) == 1 else
                       results_dir() / f"compare-{datetime.now():%Y%m%d-%H%M%S}")
    files = plot_runs(runs, out)
    if not files:
        raise UserError("no figure: the runs have none of the columns the figures need "
                        "(q, dq, contact, T, grf)")
    for f in files:
        print(f)
    return 0
