"""Writing a system description as an SSP 1.0 archive (read back by :mod:`cosim.config.ssp`).

:func:`export_ssp` writes a ``.ssp`` archive that other SSP tools open (FMPy's ``fmpy.ssp``
reads it, libcosim runs it, see ``tests/cosim/interop/test_ssp.py``): the system with every
connection explicit (SSP has no auto-connect), every unit's FMU, and one ``.ssv`` parameter set
per unit holding every parameter of its FMU with the value the system gives it (its start
value, else the FMU's own). libcosim reads the SSD with literal prefixes (``ssd:``, ``ssc:``,
``ssv:``, ``osp:``), so the writer uses exactly those.
"""

from __future__ import annotations

import logging
import math
import zipfile
from datetime import UTC, datetime
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

from quadcosim.cosim.config.ssp import (
    FMU_MIME,
    OSP_ANNOTATION,
    QC_ANNOTATION,
    RESOURCES,
    SSD_FILE,
    TYPES,
    _q,
    _typed,
)
from quadcosim.cosim.config.system import SystemConfig, UnitConfig
from quadcosim.cosim.errors import ConfigError
from quadcosim.cosim.master.core import Master

log = logging.getLogger(__name__)


def _text(kind: str, value: Any) -> str:
    """An SSV/XML attribute for ``value`` (Real: shortest repr that round-trips; infinities
    as xs:double spells them, ``INF`` and ``-INF``)."""
    if kind == "Real":
        v = float(value)
        if math.isnan(v):
            raise ConfigError(f"a Real parameter value {v!r} cannot be written to SSP")
        if math.isinf(v):
            return "INF" if v > 0 else "-INF"
        return repr(v)
    if kind == "Boolean":
        return "true" if value else "false"
    return str(value)


# ---------------------------------------------------------------------------- export
def export_ssp(system: SystemConfig, out: Path, stop_time: float | None = None,
               step: float | None = None) -> Path:
    """Write ``system`` as an SSP 1.0 archive.

    Parameters
    ----------
    system : SystemConfig
        The system (auto-connections are resolved into explicit SSP connections).
    out : Path
        The ``.ssp`` file to write.
    stop_time, step : float, optional
        Override the system's experiment (s).

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    ConfigError
        Everything our master's checks reject (the exported system runs as it is).
    """
    out = Path(out)
    if out.suffix != ".ssp":
        raise ConfigError(f"--out {out}: an SSP archive must end in .ssp")
    master = Master(system, stop_time=stop_time, step=step)
    master.check()
    fmu_names = _fmu_names(system)

    root = ET.Element(_q("ssd", "SystemStructureDescription"), {
        "version": "1.0", "name": system.name, "generationTool": "quadcosim",
        "generationDateAndTime": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")})
    sys_el = ET.SubElement(root, _q("ssd", "System"), {"name": system.name}
                           | ({"description": system.description} if system.description else {}))
    elements = ET.SubElement(sys_el, _q("ssd", "Elements"))
    ssv_files: dict[str, bytes] = {}
    for name, unit in master.units.items():
        comp = ET.SubElement(elements, _q("ssd", "Component"), {
            "name": name, "type": FMU_MIME, "source": f"{RESOURCES}/{fmu_names[name]}",
            "implementation": "CoSimulation"})
        conns = ET.SubElement(comp, _q("ssd", "Connectors"))
        for v in [*unit.inputs(), *unit.outputs()]:
            if v.type not in TYPES:
                continue
            c = ET.SubElement(conns, _q("ssd", "Connector"), {"name": v.name,
                                                              "kind": v.causality})
            ET.SubElement(c, _q("ssc", v.type))
        values = _parameter_values(system.units[name], unit)
        if values:
            ssv = f"{RESOURCES}/{name}.ssv"
            ssv_files[ssv] = _ssv_bytes(name, values)
            binds = ET.SubElement(comp, _q("ssd", "ParameterBindings"))
            ET.SubElement(binds, _q("ssd", "ParameterBinding"), {"source": ssv})
    connections = ET.SubElement(sys_el, _q("ssd", "Connections"))
    for c in master.connections:
        ET.SubElement(connections, _q("ssd", "Connection"), {
            "startElement": c.src_unit, "startConnector": c.src_var,
            "endElement": c.dst_unit, "endConnector": c.dst_var})
    if not master.connections:
        sys_el.remove(connections)

    exp = ET.SubElement(root, _q("ssd", "DefaultExperiment"), {
        "startTime": repr(master.t0), "stopTime": repr(master.stop_time)})
    ann = ET.SubElement(ET.SubElement(exp, _q("ssd", "Annotations")), _q("ssc", "Annotation"),
                        {"type": OSP_ANNOTATION})
    ET.SubElement(ET.SubElement(ann, _q("osp", "Algorithm")), _q("osp", "FixedStepAlgorithm"),
                  {"baseStepSize": repr(master.h)})
    ET.SubElement(ET.SubElement(root, _q("ssd", "Annotations")), _q("ssc", "Annotation"),
                  {"type": QC_ANNOTATION}).append(_qc_element(system, master.h))
    ET.indent(root, space="  ")
    ssd = ET.tostring(root, encoding="utf-8", xml_declaration=True)

    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr(SSD_FILE, ssd)
        done: set[str] = set()
        for name, cfg in system.units.items():
            arc = f"{RESOURCES}/{fmu_names[name]}"
            if arc not in done:
                z.write(cfg.fmu, arc)
                done.add(arc)
        for arc, data in ssv_files.items():
            z.writestr(arc, data)
    tmp.replace(out)
    log.info("wrote %s: %d component(s), %d connection(s)", out, len(system.units),
             len(master.connections))
    return out


def _fmu_names(system: SystemConfig) -> dict[str, str]:
    """Unit -> file name in resources/: one entry per distinct FMU file, names made unique."""
    by_file: dict[Path, str] = {}
    taken: set[str] = set()
    out: dict[str, str] = {}
    for name, unit in system.units.items():
        path = Path(unit.fmu).resolve()
        if path not in by_file:
            fname = path.name if path.name not in taken else f"{name}-{path.name}"
            by_file[path] = fname
            taken.add(fname)
        out[name] = by_file[path]
    return out


def _parameter_values(cfg: UnitConfig, unit) -> list[tuple[str, str, Any]]:
    """(name, type, value) of every settable parameter, then of the start values of inputs."""
    rows = []
    for v in unit.md.modelVariables:
        settable = v.causality == "parameter" and v.variability != "constant" \
            and v.initial != "calculated"
        if (settable or (v.causality == "input" and v.name in cfg.start)) and v.type in TYPES:
            raw = cfg.start.get(v.name, v.start)
            if raw is None:
                continue
            value = _typed(v.type, raw, f"unit '{cfg.name}': {v.name}")
            if v.type == "Real" and math.isinf(value) and v.start is not None and \
                    _typed("Real", v.start, v.name) == value:
                # the FMU's own start value; left out because libcosim cannot read INF
                log.info("unit '%s': %s = %s is the FMU's start value: not written to the SSV",
                         cfg.name, v.name, value)
                continue
            rows.append((v.name, v.type, value))
    return rows


def _ssv_bytes(name: str, values: list[tuple[str, str, Any]]) -> bytes:
    root = ET.Element(_q("ssv", "ParameterSet"), {"version": "1.0", "name": name})
    params = ET.SubElement(root, _q("ssv", "Parameters"))
    for pname, kind, value in values:
        p = ET.SubElement(params, _q("ssv", "Parameter"), {"name": pname})
        ET.SubElement(p, _q("ssv", kind), {"value": _text(kind, value)})
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="utf-8", xml_declaration=True)


def _qc_element(system: SystemConfig, h: float) -> ET.Element:
    el = ET.Element(_q("qc", "System"), {"step": repr(h), "scheme": system.scheme,
                                         "outputInterval": str(system.output_interval),
                                         "outputFormat": system.output_format}
                    | ({"order": " ".join(system.order)} if system.order else {}))
    for u in system.units.values():
        if u.role:
            ET.SubElement(el, _q("qc", "Unit"), {"name": u.name, "role": u.role})
    f = system.fall
    ET.SubElement(el, _q("qc", "Fall"), {
        "enabled": _text("Boolean", f.enabled), "unit": f.unit, "minHeight": repr(f.min_height),
        "maxTilt": repr(f.max_tilt), "stop": _text("Boolean", f.stop)})
    return el
