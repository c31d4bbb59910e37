"""The ``quadcosim`` sub-commands, one ``cmd_NAME(args) -> exit status`` each with the function
adding its arguments, registered with ``@command`` in the order ``quadcosim --help`` lists them.

The commands only read their arguments, call the library and print; the work is done in the
layers below (``cosim.run``, ``cosim.fmi``, ``cosim.studies``, ...).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from datetime import datetime
from pathlib import Path

from fmpy.validation import validate_fmu
from quadcosim.cosim.analysis.scenario_metrics import format_targets
from quadcosim.cosim.cli.registry import UserError, command
from quadcosim.cosim.config.files import parse_set
from quadcosim.cosim.config.load import load_system
from quadcosim.cosim.config.scenario import load_scenario
from quadcosim.cosim.config.system import DEFAULT_SYSTEM, OUTPUT_FORMATS, SystemConfig
from quadcosim.cosim.export.builder import FMU_SPECS, CUnitSpec, build_fmu, skipped_platforms
from quadcosim.cosim.fmi.contract_check import CONTRACTS, check_contract, compact
from quadcosim.cosim.fmi.fmu_file import feedthrough_outputs, fmu_platforms, load_description
from quadcosim.cosim.interop.libcosim import run_libcosim, write_results
from quadcosim.cosim.interop.ssp import export_ssp
from quadcosim.cosim.master.core import DEFAULT_STOP_TIME
from quadcosim.cosim.master.inputs import InputTable
from quadcosim.cosim.master.schemes import SCHEMES
from quadcosim.cosim.paths import default_fmu_dir, results_dir
from quadcosim.cosim.results.reading import read_run
from quadcosim.cosim.run.runner import RunFailedError, RunRequest, default_run_dir, run
from quadcosim.cosim.studies import returnmap as rm
from quadcosim.cosim.tools import bench
from quadcosim.cosim.viz import animate
from quadcosim.cosim.viz.plots import plot_runs
from quadcosim.cosim.viz.progress import ProgressBar

log = logging.getLogger("quadcosim")


def apply_sets(system: SystemConfig, items: list[str]) -> SystemConfig:
    """Apply ``--set UNIT.NAME=VALUE`` arguments (start values or parameters) to ``system``."""
    for item in items:
        system.set_start(*parse_set(item, "--set"), "--set")
    return system


def _show_progress(choice: str) -> bool:
    """``--progress auto|always|never``: auto draws only when stderr is a terminal."""
    return choice == "always" or (choice == "auto" and sys.stderr.isatty())


# ------------------------------------------------------------------------------ build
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
        guards, entries = bench.guard_report(args.step, jobs)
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
    if _show_progress(args.progress):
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


# ------------------------------------------------------------------------------ validate / info
def _setup_fmu_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("fmu", type=Path, metavar="FMU", help="an FMI 2.0 co-simulation FMU")
    p.add_argument("--role", choices=("plant", "controller"),
                   help="also check the robot unit contract of this role (validate: fails "
                        "when it is not met; without --role only FMPy's validation counts)")


def feedthrough_text(md) -> str:
    """Which outputs depend directly on inputs, as the master reads them."""
    listed, unlisted = feedthrough_outputs(md)
    parts = []
    if listed:
        parts.append(compact(listed))
    if unlisted:
        parts.append(f"{compact(unlisted)} (no dependency list: taken to depend on every "
                     "input)")
    return "; ".join(parts) if parts else "none"


def _contract_lines(md, role: str | None) -> tuple[list[str], bool]:
    """Lines saying which contract the FMU meets (or why none); whether one is met."""
    reports = {r: check_contract(md, r) for r in ([role] if role else CONTRACTS)}
    met = [r for r, rep in reports.items() if rep.ok]
    lines = [f"meets the {r} contract ({reports[r].contract}, docs/contract.md)" for r in met]
    if not met:
        fmu = md.coSimulation.modelIdentifier + ".fmu"
        lines += [rep.message(md.modelName, fmu) for rep in reports.values()]
    return lines, bool(met)


def _setup_validate(p: argparse.ArgumentParser) -> None:
    _setup_fmu_arg(p)
    p.add_argument("--fix", action="store_true",
                   help="repair the tolerated departures in place first (as fix-description "
                        "does), then validate")


@command("validate", "check an FMU: FMPy's validation (and with --role the unit contract)",
         _setup_validate)
def cmd_validate(args: argparse.Namespace) -> int:
    from quadcosim.cosim.fmi.repair import classify, repair_fmu

    if args.fix:
        repair_fmu(args.fmu, args.fmu)
        print(f"{args.fmu}: model description repaired")
    md = load_description(args.fmu, args.fmu.stem)
    tolerated, problems = classify(validate_fmu(str(args.fmu)))
    for p, meaning in tolerated:
        print(f"warning: FMPy: {p}\n  tolerated: {meaning}; fix: quadcosim fix-description "
              f"{args.fmu}")
    for p in problems:
        print(f"FMPy: {p}")
    print(f"{args.fmu}: FMPy validation: "
          + ("no problems" if not problems else f"{len(problems)} problem(s)")
          + (f", {len(tolerated)} tolerated departure(s) from the standard (warnings above)"
             if tolerated else ""))
    lines, contract_ok = _contract_lines(md, args.role)
    for line in lines:
        print(line)
    if args.role is None:
        print("robot contract not checked (no --role): a valid FMU passes whatever its "
              "variables; use --role plant|controller for a robot unit")
    return 0 if not problems and (contract_ok or args.role is None) else 1


def _setup_fix(p: argparse.ArgumentParser) -> None:
    p.add_argument("fmu", type=Path, metavar="FMU", help="an FMI 2.0 co-simulation FMU")
    p.add_argument("--out", type=Path, metavar="FILE.fmu",
                   help="write the repaired FMU here (default: repair the FMU in place)")


@command("fix-description", "repair the departures from FMI 2.0 that validate tolerates "
         "(e.g. pythonfmu's missing InitialUnknowns)", _setup_fix)
def cmd_fix_description(args: argparse.Namespace) -> int:
    from quadcosim.cosim.fmi.repair import repair_fmu

    out = repair_fmu(args.fmu, args.out or args.fmu)
    print(f"{out}: model description repaired")
    return 0


def _setup_info_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("fmu", type=Path, metavar="FMU|RUN",
                   help="an FMI 2.0 or 3.0 co-simulation FMU, or a run folder (its columns)")
    p.add_argument("--role", choices=("plant", "controller"),
                   help="also check the robot unit contract of this role")


def run_columns_text(run_dir: Path) -> list[str]:
    """The lines of ``quadcosim info RUN``: each recorded column with its unit, variable,
    type and unit of measure (from the run's summary.json)."""
    summary_file = run_dir / "summary.json"
    if not summary_file.is_file():
        raise UserError(f"{run_dir}: no summary.json (is it a run folder?)")
    summary = json.loads(summary_file.read_text(encoding="utf-8"))
    table = summary.get("columns")
    if not table:
        raise UserError(f"{summary_file}: no column table (a run of an older version; run it "
                        "again)")
    lines = [f"{run_dir}: {summary.get('status', '?')} run of {summary.get('name', '?')}, "
             f"t = {summary.get('start_time')} .. {summary.get('end_time')} s"]
    for file in ("results", "strings"):
        rows = [c for c in table if c["file"] == file]
        if not rows:
            continue
        name = "results.npy" if (run_dir / "results.npy").is_file() and file == "results" \
            else f"{file}.csv"
        lines.append(f"  {name}: time, then {len(rows)} column(s)")
        width = max(len(c["column"]) for c in rows)
        for c in rows:
            measure = f" [{c['measure']}]" if c.get("measure") else ""
            items = (" {" + ", ".join(f"{k}: {v}" for k, v in c["items"].items()) + "}"
                     if c.get("items") else "")
            lines.append(f"    {c['column']:<{width}}  {c['unit']}.{c['variable']} "
                         f"({c['type']}, {c['causality']}){measure}{items}")
    return lines


@command("info", "an FMU's variables and whether it meets the plant or controller contract; "
         "a run folder's columns", _setup_info_args)
def cmd_info(args: argparse.Namespace) -> int:
    if args.fmu.is_dir():
        for line in run_columns_text(args.fmu):
            print(line)
        return 0
    md = load_description(args.fmu, args.fmu.stem)
    cs = md.coSimulation
    de = md.defaultExperiment
    print(f"{args.fmu}")
    print(f"  model {md.modelName!r}, FMI {md.fmiVersion} co-simulation, identifier "
          f"{cs.modelIdentifier}, generated by {md.generationTool or '?'}")
    if md.description:
        print(f"  {md.description}")
    if de is not None:
        print(f"  default experiment: start {de.startTime}, stop {de.stopTime}, "
              f"step {de.stepSize}")
    print(f"  variable step size: {bool(cs.canHandleVariableCommunicationStepSize)}, "
          f"get/set state: {bool(cs.canGetAndSetFMUstate)}, "
          f"serialize state: {bool(cs.canSerializeFMUstate)}")
    platforms, python = fmu_platforms(args.fmu)
    print(f"  binaries: {', '.join(platforms) or 'none'}")
    if python:
        print(f"  Python it starts in a host without one: {python}")
    by_causality: dict[str, list] = {}
    for v in md.modelVariables:
        by_causality.setdefault(v.causality, []).append(v)
    for caus in ("input", "output", "parameter", "calculatedParameter", "local",
                 "independent"):
        vs = by_causality.get(caus, [])
        if not vs:
            continue
        print(f"  {caus}s ({len(vs)}):")
        for kind in ("Real", "Integer", "Boolean", "String", "Enumeration"):
            names = [v.name for v in vs if v.type == kind]
            if names:
                print(f"    {kind}: {compact(names)}")
    print(f"  direct feedthrough: {feedthrough_text(md)}")
    lines, _ = _contract_lines(md, args.role)
    for line in lines:
        print(f"  {line}")
    return 0


# ------------------------------------------------------------------------------ SSP / libcosim
def _setup_system_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--system", metavar="NAME|FILE", default=DEFAULT_SYSTEM,
                   help=f"system description: TOML, .ssp or a name in params/systems/ "
                        f"(default: {DEFAULT_SYSTEM!r})")
    p.add_argument("--stop-time", type=float, metavar="S", help="stop time (s)")
    p.add_argument("--step", type=float, metavar="H", help="communication step h (s)")
    p.add_argument("--set", action="append", default=[], metavar="UNIT.NAME=VALUE",
                   help="start value or parameter, e.g. plant.initial.q[4]=0.1 (repeatable)")


def _load_with_sets(args: argparse.Namespace) -> SystemConfig:
    """``--system`` with the ``--set`` arguments applied."""
    return apply_sets(load_system(args.system), args.set)


def _setup_export_ssp(p: argparse.ArgumentParser) -> None:
    _setup_system_args(p)
    p.add_argument("--out", type=Path, required=True, metavar="FILE.ssp",
                   help="the SSP archive to write")


@command("export-ssp", "write a system as an SSP 1.0 archive (SystemStructure.ssd, FMUs, "
         ".ssv parameter sets)", _setup_export_ssp)
def cmd_export_ssp(args: argparse.Namespace) -> int:
    out = export_ssp(_load_with_sets(args), args.out, args.stop_time, args.step)
    print(out)
    return 0


def _setup_run_libcosim(p: argparse.ArgumentParser) -> None:
    _setup_system_args(p)
    p.add_argument("--out", type=Path, metavar="DIR",
                   help="folder for results.csv and summary.json (default: "
                        "results/<date>-<time>-libcosim-<name>)")
    p.add_argument("--last-value-observer", action="store_true",
                   help="also attach libcosim's last-value observer, as its users do: it "
                        "reads every variable of every unit, in initialization mode too "
                        "(summary.json: last_values)")


@command("run-libcosim", "run a system under libcosim (a second, independent master) for "
         "comparison", _setup_run_libcosim)
def cmd_run_libcosim(args: argparse.Namespace) -> int:
    system = _load_with_sets(args)
    result = run_libcosim(system, args.stop_time, args.step,
                          last_value_observer=args.last_value_observer)
    out = args.out or default_run_dir(f"libcosim-{system.name}")
    write_results(result, out)
    if result.status == "failed":
        print(f"quadcosim run-libcosim: failed: libcosim stopped at t = {result.end_time:.9g} s: "
              f"{result.error}", file=sys.stderr)
        print(f"run folder: {out}")
        return 1
    print(f"completed under libcosim: t = {result.end_time:.6g} s, step {result.step_ns} ns, "
          f"{result.wall_time:.2f} s wall")
    print(f"results: {out}")
    return 0


# ------------------------------------------------------------------------------ animate
@command("animate", "a 3D animation of runs (MP4 or GIF, headless), or a replay in Exudyn's "
         "viewer", animate.add_arguments)
def cmd_animate(args: argparse.Namespace) -> int:
    return animate.run_command(args)


# ------------------------------------------------------------------------------ eig / sweep
#: the thesis's spectral radii (§4.2, table of the eigenvalue optimization)
THESIS_SPECTRAL_RADIUS = {"empirical": 2.576, "optimized": 0.9349}


def _setup_eig(p: argparse.ArgumentParser) -> None:
    p.add_argument("--system", metavar="NAME|FILE", default="trot",
                   help="system description (default: trot)")
    p.add_argument("--gains", action="append", default=[], metavar="NAME",
                   help="controller gain set (repeatable: one analysis each, one figure); "
                        "default: the parameter file's control.gain_set")
    p.add_argument("--set", action="append", default=[], metavar="UNIT.NAME=VALUE",
                   help="start value or parameter, e.g. controller.gains.tuned.k_pitch=200")
    p.add_argument("--settle-time", type=float, default=rm.DEFAULT_SETTLE_TIME, metavar="S",
                   help="trot this long before the first apex is taken (s)")
    p.add_argument("--eps", type=float, nargs="+", metavar="EPS",
                   help="relative finite-difference steps (several: the step-size study; "
                        "default 1e-1 .. 1e-5)")
    p.add_argument("--markov-strides", type=int, default=rm.DEFAULT_MARKOV_STRIDES, metavar="N",
                   help="strides of the Markov-parameter runs for the full-state modes (0: off)")
    p.add_argument("--check-strides", type=int, default=rm.DEFAULT_CHECK_STRIDES, metavar="N",
                   help="strides of the linearization check (0: off)")
    p.add_argument("--check-amplitude", type=float, nargs="+", metavar="A",
                   help="sizes of the check perturbations, in units of the state scales")
    p.add_argument("--out", type=Path, metavar="DIR",
                   help="folder for eig.json and eigenvalues.png (default: results/eig-<time>)")
    p.add_argument("--json", action="store_true", help="machine-readable output on stdout")


@command("eig", "return-map eigenvalues of the trot (thesis §4.2): apex k -> k + 2, Jacobian, "
         "step-size study, linearization check", _setup_eig)
def cmd_eig(args: argparse.Namespace) -> int:
    kw = {"settle_time": args.settle_time, "markov_strides": args.markov_strides,
          "check_strides": args.check_strides}
    if args.eps:
        kw["eps"] = tuple(args.eps)
    if args.check_amplitude:
        kw["check_amplitudes"] = tuple(args.check_amplitude)
    options = rm.ReturnMapOptions(**kw)
    results = []
    for gain_set in args.gains or [None]:
        system = load_system(args.system)
        if gain_set:
            rm.select_gain_set(system, gain_set)
        apply_sets(system, args.set)
        label = gain_set or "default gains"
        log.info("return map of %s", label)
        results.append((label, rm.analyze(system, options)))
    out = args.out or results_dir() / f"eig-{datetime.now():%Y%m%d-%H%M%S}"
    out.mkdir(parents=True, exist_ok=True)
    thesis = [(f"thesis {k}", v) for k, v in THESIS_SPECTRAL_RADIUS.items()
              if not args.gains or k in args.gains]
    fig = rm.plot_eigenvalues(results, out / "eigenvalues.png", thesis)
    data = {"results": {label: r.to_dict() for label, r in results},
            "thesis_spectral_radius": THESIS_SPECTRAL_RADIUS, "figure": str(fig)}
    (out / "eig.json").write_text(json.dumps(data, indent=1), encoding="utf-8")
    if args.json:
        print(json.dumps(data, indent=1))
    else:
        for label, r in results:
            print(rm.format_result(r, label))
            if label in THESIS_SPECTRAL_RADIUS:
                print(f"thesis ({label} gains): spectral radius "
                      f"{THESIS_SPECTRAL_RADIUS[label]}")
            print()
        print(f"figure: {fig}\ndata: {out / 'eig.json'}")
    return 0 if all(r.status == "ok" for _, r in results) else 2


def _setup_sweep(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", metavar="FILE", help="sweep description: a TOML file or a name in "
                   "params/sweeps/")
    p.add_argument("--out", type=Path, metavar="DIR",
                   help="results folder (default: results/sweeps/<name>; an existing one "
                        "resumes)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="an existing Dask scheduler, e.g. tcp://10.0.0.5:8786 (default: a "
                        "local cluster)")
    p.add_argument("--workers", type=int, metavar="N",
                   help="worker processes of the local cluster (default: the cores)")
    p.add_argument("--progress", choices=("auto", "always", "never"), default="auto",
                   help="progress line on stderr (auto: only on a terminal)")
    p.add_argument("--json", action="store_true", help="machine-readable summary")


@command("sweep", "grid / random / refinement search over controller gains on Dask",
         _setup_sweep)
def cmd_sweep(args: argparse.Namespace) -> int:
    # lazy: cosim.studies.sweep imports dask.distributed (~0.3 s), which only this command uses
    from quadcosim.cosim.studies.sweep import format_summary, load_sweep, run_sweep

    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers {args.workers}: expected >= 1")
    spec = load_sweep(args.file)
    summary = run_sweep(spec, args.out, args.scheduler, args.workers,
                        _show_progress(args.progress))
    print(json.dumps(summary.to_dict(), indent=1) if args.json
          else format_summary(spec, summary))
    return 0 if summary.errors == 0 else 1
