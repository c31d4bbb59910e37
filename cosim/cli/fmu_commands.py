"""The sub-commands that look at one FMU or run folder: ``validate``, ``fix-description``,
``info`` (registered after :mod:`cosim.cli.commands`' ones)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from fmpy.validation import validate_fmu
from quadcosim.cosim.cli.registry import UserError, command
from quadcosim.cosim.fmi.contract_check import CONTRACTS, check_contract, compact
from quadcosim.cosim.fmi.fmu_file import feedthrough_outputs, fmu_platforms, load_description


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
