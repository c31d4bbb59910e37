"""The sub-commands over a whole system or study: ``export-ssp``, ``run-libcosim``,
``animate``, ``eig``, ``sweep`` (registered after :mod:`cosim.cli.fmu_commands`' ones)."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from datetime import datetime
from pathlib import Path

from quadcosim.cosim.cli.common import apply_sets, show_progress
from quadcosim.cosim.cli.registry import UserError, command
from quadcosim.cosim.config.load import load_system
from quadcosim.cosim.config.system import DEFAULT_SYSTEM, SystemConfig
from quadcosim.cosim.interop.libcosim import run_libcosim, write_results
from quadcosim.cosim.interop.ssp import export_ssp
from quadcosim.cosim.paths import results_dir
from quadcosim.cosim.run.runner import default_run_dir
from quadcosim.cosim.studies import returnmap as rm
from quadcosim.cosim.viz import animate

log = logging.getLogger("quadcosim")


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
                        show_progress(args.progress))
    print(json.dumps(summary.to_dict(), indent=1) if args.json
          else format_summary(spec, summary))
    return 0 if summary.errors == 0 else 1
