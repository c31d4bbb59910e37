"""``documentation/index.html`` of a Python-backed FMU: what a user of the FMU alone needs.

Generated at build time from the FMU's own model description (every variable: causality,
type, unit, start, description) and the facts of ``docs/contract.md`` (the meaning, unit and
frame of the contract's vectors, element by element), plus the communication steps it takes,
how to connect it, what the target machine needs (the glibc its binaries need, found by
:func:`cosim.export.linkage.glibc_needed`) and where the licences are.
"""

from __future__ import annotations

import html
import re
from pathlib import Path
from xml.etree import ElementTree as ET

from quadcosim.cosim.paths import ROOT

CONTRACT = ROOT / "docs" / "contract.md"
_RANGE = re.compile(r"`(\w+)(?:\[(\d+)(?:\.\.(\d+))?\])?`")


def contract_facts(robot: str, path: Path = CONTRACT) -> dict[str, dict[str, str]]:
    """Element name (``q[4]``) -> ``{"meaning", "unit", "frame"}`` from the tables of
    docs/contract.md: the coordinates' and every unit table of ``robot`` ("quadruped" or
    "planar leg"). Empty when the file is not there (an installed package)."""
    if not path.is_file():
        return {}
    out: dict[str, dict[str, str]] = {}
    section, header = "", []
    for line in path.read_text().splitlines():
        if line.startswith("## "):
            section, header = line[3:].lower(), []
            continue
        if not line.startswith("|"):
            header = []
            continue
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if not header:
            header = [c.lower() for c in cells]
            continue
        if set("".join(cells)) <= set("-: "):
            continue
        mine = ("planar" in section) == (robot == "planar leg")
        if not mine and "coordinates" not in section:
            continue
        if "coordinates" in section and robot == "planar leg":
            continue
        row = dict(zip(header, cells, strict=False))
        names = row.get("variable") or row.get("index") or ""
        facts = {k: row.get(k, "").strip("`") for k in ("meaning", "unit", "frame")}
        for m in _RANGE.finditer(names):
            base, first, last = m.group(1), m.group(2), m.group(3) or m.group(2)
            keys = [base] if first is None else [f"{base}[{i}]"
                                                  for i in range(int(first), int(last) + 1)]
            for k in keys:
                old = out.get(k, {})
                out[k] = {f: old.get(f) or facts[f] for f in facts}  # the first table wins
    return out


def index_html(description: bytes, glibc: str, runtime_note: str,
               system_libs: list[str]) -> bytes:
    """The page for the FMU whose ``modelDescription.xml`` is ``description``."""
    root = ET.fromstring(description)
    name = root.get("modelName", "?")
    variables = root.find("ModelVariables").findall("ScalarVariable")
    robot = "planar leg" if any(v.get("name") == "q[5]" for v in variables) and not any(
        v.get("name") == "q[6]" for v in variables) else "quadruped"
    facts = contract_facts(robot)
    starts = {v.get("name"): (v.find("Real") if v.find("Real") is not None else v[0]).get(
        "start") for v in variables if len(v)}
    inner = starts.get("integrator.inner_step")
    structure = root.find("ModelStructure/Outputs")
    direct = structure is not None and any(u.get("dependencies") for u in structure)
    feedthrough = ("Some outputs depend directly on inputs (ModelStructure): a Gauss-Seidel "
                   "scheme or an algebraic loop solver is needed where it closes a loop."
                   if direct else "It has no direct feedthrough: every output at t_n depends "
                   "on its state only, so a Jacobi scheme (every unit steps from the outputs "
                   "at t_n) is exact; inputs set before a step act over that whole step.")
    causality = {v.get("name"): v.get("causality") for v in variables}
    if causality.get("q[1]") == "output" and causality.get("T[1]") == "input":
        role = (f"As a {robot} plant it takes the joint torques T and gives q, dq and contact "
                "to a controller of the same contract (the project's docs/contract.md).")
    elif causality.get("q[1]") == "input" and causality.get("T[1]") == "output":
        role = (f"As a {robot} controller it takes q, dq and contact from a plant of the same "
                "contract (the project's docs/contract.md) and gives the joint torques T.")
    else:
        role = "Connect its inputs and outputs by name and type."
    e = html.escape
    rows = []
    for v in variables:
        kind = v[0].tag if len(v) else "?"
        fact = facts.get(v.get("name"), {})
        unit = v[0].get("unit") if len(v) else None
        rows.append("<tr>" + "".join(f"<td>{e(str(c or ''))}</td>" for c in (
            v.get("name"), v.get("causality", "local"), v.get("variability", "continuous"),
            kind, unit or fact.get("unit", ""), fact.get("frame", ""),
            starts.get(v.get("name")), fact.get("meaning") or v.get("description", ""))) + "</tr>")
    sample = starts.get("control.sample_period")
    step = (f"an integer multiple of <code>integrator.inner_step</code> (start {e(inner)} s), "
            "at most 1e7 inner steps per communication step" if inner else
            f"one that divides <code>control.sample_period</code> (start {e(sample)} s) a whole "
            "number of times" if sample else "any positive step (variable steps allowed)")
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{e(name)}</title></head>
<body>
<h1>{e(name)}</h1>
<p>{e(root.get("description", ""))}</p>
<p>FMI {e(root.get("fmiVersion", ""))} co-simulation FMU made by {e(root.get("generationTool",
                                                                              ""))}.</p>
<h2>What it needs</h2>
<p>x86-64 Linux with glibc {e(glibc)} or newer and these system libraries (every Linux
desktop has them; a minimal container may lack the graphics ones exudyn links, libGL and
libX11): <code>{e(" ".join(system_libs))}</code>. No Python, no virtual environment, no numpy
or exudyn installed. {e(runtime_note)} Licences of everything it carries:
<code>resources/licenses/</code>.</p>
<h2>Communication steps</h2>
<p>Communication step: {step}. Units: SI, angles in radians.</p>
<h2>How to connect it</h2>
<p>Load it in any FMI co-simulation host. {e(feedthrough)} {e(role)} Vectors are scalars
<code>q[1]</code>..<code>q[n]</code> in FMI 2.0 and arrays in FMI 3.0.</p>
<h2>Variables</h2>
<table border="1">
<tr><th>name</th><th>causality</th><th>variability</th><th>type</th><th>unit</th><th>frame</th>
<th>start</th><th>meaning</th></tr>
{chr(10).join(rows)}
</table>
</body></html>
"""
    return page.encode()
