"""Reading SSP 1.0 archives (System Structure and Parameterization, Modelica Association).

:func:`load_ssp` reads a ``.ssp`` archive into a :class:`~cosim.config.system.SystemConfig`
(``quadcosim run --system FILE.ssp``); :mod:`cosim.interop.ssp` writes them. The archive::

    SystemStructure.ssd        the system: components, connectors, explicit connections
    resources/NAME.fmu         every unit's FMU (one copy per distinct file)
    resources/UNIT.ssv         one parameter set per unit

What SSP 1.0 has no element for is kept in two annotations that other tools ignore:

* ``com.opensimulationplatform`` in ``DefaultExperiment``: ``osp:FixedStepAlgorithm
  baseStepSize``, libcosim's own way to say the communication step;
* ``org.quadcosim.system`` at the end of the SSD: step, coupling scheme, unit roles, step
  order, fall detection, output interval (see :data:`QC_NS`).

The reader does not support what our master cannot run: nested systems, signal dictionaries,
connections to system connectors, linear transformations and parameter mappings. It checks
the SSD against the SSP 1.0 XSD that FMPy ships (``fmpy/ssp/schema``) and names the file,
element and problem.
"""

from __future__ import annotations

import logging
import zipfile
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

import fmpy
from lxml import etree
from quadcosim.cosim.cache import extract, file_sha256
from quadcosim.cosim.config.system import SystemConfig, system_from_dict
from quadcosim.cosim.errors import ConfigError

log = logging.getLogger(__name__)

SSD_FILE = "SystemStructure.ssd"
RESOURCES = "resources"
FMU_MIME = "application/x-fmu-sharedlibrary"
NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
}
#: namespace of our own annotation
QC_NS = "https://github.com/quadcosim/ssp/1"
QC_ANNOTATION = "org.quadcosim.system"
OSP_ANNOTATION = "com.opensimulationplatform"
#: SSP connector/parameter types we read and write (FMI 2.0 types)
TYPES = ("Real", "Integer", "Boolean", "String")

for _p, _uri in (*NS.items(), ("qc", QC_NS)):
    ET.register_namespace(_p, _uri)


def _q(prefix: str, tag: str) -> str:
    return f"{{{QC_NS if prefix == 'qc' else NS[prefix]}}}{tag}"


# ---------------------------------------------------------------------------- values
def _typed(kind: str, raw: Any, where: str) -> Any:
    """A value of FMI type ``kind`` from a start string, a TOML value or an SSV attribute."""
    try:
        if kind == "Real":
            if isinstance(raw, bool):
                raise ValueError
            return float(raw)
        if kind in ("Integer", "Enumeration"):
            if isinstance(raw, bool):
                raise ValueError
            value = float(raw) if isinstance(raw, float) else int(str(raw))
            if isinstance(value, float):
                if not value.is_integer():
                    raise ValueError
                value = int(value)
            return value
        if kind == "Boolean":
            if isinstance(raw, bool):
                return raw
            text = str(raw).strip().lower()
            if text in ("true", "1"):
                return True
            if text in ("false", "0"):
                return False
            raise ValueError
        if kind == "String":
            return str(raw)
    except (TypeError, ValueError):
        pass
    raise ConfigError(f"{where} = {raw!r}: expected a value of type {kind}")


# ---------------------------------------------------------------------------- validation
def validate_ssd(xml: bytes, where: str = SSD_FILE) -> list[str]:
    """Problems of an SSD against the SSP 1.0 XSD shipped with FMPy (``[]``: valid).

    Returns ``["..."]`` with one line per schema error (``where:line: message``).
    """
    return _validate(xml, "SystemStructureDescription.xsd", where)


def validate_ssv(xml: bytes, where: str) -> list[str]:
    """Problems of an SSV parameter set against the SSP 1.0 XSD shipped with FMPy."""
    return _validate(xml, "SystemStructureParameterValues.xsd", where)


def _validate(xml: bytes, schema_file: str, where: str) -> list[str]:
    schema = etree.XMLSchema(file=str(Path(fmpy.__file__).parent / "ssp" / "schema"
                                      / schema_file))
    try:
        doc = etree.fromstring(xml)
    except etree.XMLSyntaxError as exc:
        return [f"{where}: not well-formed XML: {exc}"]
    if schema.validate(doc):
        return []
    return [f"{where}:{e.line}: {e.message}" for e in schema.error_log]


# ---------------------------------------------------------------------------- import
def extract_ssp(path: Path) -> Path:
    """Unpack an ``.ssp`` once into the extraction cache (:mod:`cosim.cache`, keyed by its
    SHA-256, beside the FMU extractions).

    Raises
    ------
    ConfigError
        If the file is missing, not a zip archive or has no ``SystemStructure.ssd``.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"SSP file {path} not found")
    if not zipfile.is_zipfile(path):
        raise ConfigError(f"{path} is not an SSP archive (not a zip file)")
    sha = file_sha256(path)

    def unpack(folder: Path) -> None:
        with zipfile.ZipFile(path) as z:
            if SSD_FILE not in z.namelist():
                raise ConfigError(f"{path} is not an SSP archive: no {SSD_FILE}")
            for member in z.namelist():  # no absolute paths or '..' out of the folder
                dest = (folder / member).resolve()
                if not dest.is_relative_to(folder.resolve()):
                    raise ConfigError(f"{path}: member {member!r} points outside the archive")
            z.extractall(folder)

    try:
        with extract(path, sha, "ssp-", unpack) as extraction:
            return extraction.path
    except zipfile.BadZipFile as exc:
        raise ConfigError(f"{path} is not a readable SSP archive: {exc}") from None


def load_ssp(path: Path) -> SystemConfig:
    """Read an SSP 1.0 archive into a :class:`~cosim.config.system.SystemConfig`.

    Raises
    ------
    ConfigError
        Naming the archive and the element, for schema violations, what the master cannot
        run (see the module docstring), missing resources and mistyped parameter values.
    """
    path = Path(path)
    folder = extract_ssp(path)
    src = f"{path}: {SSD_FILE}"
    xml = (folder / SSD_FILE).read_bytes()
    problems = validate_ssd(xml, src)
    if problems:
        raise ConfigError(f"{problems[0]} (SSP 1.0 schema; {len(problems)} problem(s))")
    root = ET.fromstring(xml)
    sys_el = root.find("ssd:System", NS)
    for tag, what in (("ssd:Elements/ssd:System", "nested systems"),
                      ("ssd:Elements/ssd:SignalDictionaryReference", "signal dictionaries"),
                      ("ssd:Elements/*/ssd:ParameterBindings/ssd:ParameterBinding/"
                       "ssd:ParameterMapping", "parameter mappings")):
        if sys_el.find(tag, NS) is not None:
            raise ConfigError(f"{src}: {what} are not supported by the quadcosim master")

    qc = root.find(f"ssd:Annotations/ssc:Annotation[@type='{QC_ANNOTATION}']/"
                   f"{{{QC_NS}}}System", NS)
    roles = {u.get("name"): u.get("role", "")
             for u in (qc.findall(f"{{{QC_NS}}}Unit") if qc is not None else [])}
    # the SSP's structure is checked here; the system it describes goes through the one
    # validator of system descriptions (cosim.config.system.system_from_dict) as a TOML would
    units: dict[str, dict[str, Any]] = {}
    for comp in sys_el.findall("ssd:Elements/ssd:Component", NS):
        name = comp.get("name")
        where = f"{src}: Component {name!r}"
        if comp.get("type", FMU_MIME) != FMU_MIME:
            raise ConfigError(f"{where}: type {comp.get('type')!r}; only FMUs ({FMU_MIME}) "
                              "are supported")
        fmu = (folder / comp.get("source")).resolve()
        if not fmu.is_relative_to(folder.resolve()) or not fmu.is_file():
            raise ConfigError(f"{where}: source {comp.get('source')!r} is not a file in the "
                              "archive")
        start: dict[str, Any] = {}
        for binding in comp.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
            start.update(_binding_values(binding, folder, f"{where} ParameterBinding"))
        units[name] = {"fmu": str(fmu), "role": roles.get(name, ""), "start": start}
    if not units:
        raise ConfigError(f"{src}: the system has no components")

    connections = []
    for c in sys_el.findall("ssd:Connections/ssd:Connection", NS):
        ends = (c.get("startElement"), c.get("startConnector"), c.get("endElement"),
                c.get("endConnector"))
        where = f"{src}: Connection {ends[0]}.{ends[1]} -> {ends[2]}.{ends[3]}"
        if ends[0] is None or ends[2] is None:
            raise ConfigError(f"{where}: connections to the system's own connectors are not "
                              "supported")
        if c.find("ssc:LinearTransformation", NS) is not None or len(c.findall("ssc:*", NS)):
            raise ConfigError(f"{where}: transformations are not supported")
        connections.append({"from": f"{ends[0]}.{ends[1]}", "to": f"{ends[2]}.{ends[3]}"})

    data: dict[str, Any] = {"units": units, "connections": connections,
                            "auto_connect": False,
                            "description": sys_el.get("description", "")}
    exp = root.find("ssd:DefaultExperiment", NS)
    if exp is not None:
        data["start_time"] = _typed("Real", exp.get("startTime", "0"), f"{src}: startTime")
        if exp.get("stopTime"):
            data["stop_time"] = _typed("Real", exp.get("stopTime"), f"{src}: stopTime")
    osp = root.find(f"ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation[@type="
                    f"'{OSP_ANNOTATION}']/osp:Algorithm/osp:FixedStepAlgorithm", NS)
    if osp is not None:
        data["step"] = _typed("Real", osp.get("baseStepSize"), f"{src}: osp:FixedStepAlgorithm "
                                                                "baseStepSize")
    if qc is not None:
        data.update(_qc_settings(qc, f"{src}: {QC_ANNOTATION}"))
    return system_from_dict(data, path)


def _qc_settings(qc: ET.Element, where: str) -> dict[str, Any]:
    """The settings of the quadcosim annotation in the layout of a system file."""
    out: dict[str, Any] = {}
    if qc.get("step"):
        out["step"] = _typed("Real", qc.get("step"), f"{where} step")
    if qc.get("scheme"):
        out["scheme"] = qc.get("scheme")
    out["output"] = {"interval": _typed("Integer", qc.get("outputInterval", "1"),
                                        f"{where} outputInterval"),
                     "format": qc.get("outputFormat", "csv")}
    if qc.get("order"):
        out["order"] = qc.get("order").split()
    f = qc.find(f"{{{QC_NS}}}Fall")
    if f is not None:
        fall = {"enabled": _typed("Boolean", f.get("enabled", "true"), f"{where} Fall enabled"),
                "stop": _typed("Boolean", f.get("stop", "true"), f"{where} Fall stop")}
        if f.get("unit"):
            fall["unit"] = f.get("unit")
        for attr, key in (("minHeight", "min_height"), ("maxTilt", "max_tilt")):
            if f.get(attr) is not None:
                fall[key] = _typed("Real", f.get(attr), f"{where} Fall {attr}")
        out["fall"] = fall
    return out


def _binding_values(binding: ET.Element, folder: Path, where: str) -> dict[str, Any]:
    if binding.get("prefix"):
        raise ConfigError(f"{where}: prefix {binding.get('prefix')!r} is not supported")
    source = binding.get("source")
    if source is not None:
        if binding.get("sourceBase", "SSD") != "SSD":
            raise ConfigError(f"{where}: sourceBase {binding.get('sourceBase')!r} is not "
                              "supported (only SSD)")
        file = (folder / source).resolve()
        if not file.is_relative_to(folder.resolve()) or not file.is_file():
            raise ConfigError(f"{where}: source {source!r} is not a file in the archive")
        xml = file.read_bytes()
        problems = validate_ssv(xml, f"{where} {source}")
        if problems:
            raise ConfigError(f"{problems[0]} (SSP 1.0 schema)")
        pset = ET.fromstring(xml)
        where = f"{where} {source}"
    else:
        pset = binding.find("ssd:ParameterValues/ssv:ParameterSet", NS)
        if pset is None:
            return {}
    out: dict[str, Any] = {}
    for p in pset.findall("ssv:Parameters/ssv:Parameter", NS):
        name = p.get("name")
        typed = [(k, e) for k in TYPES if (e := p.find(f"ssv:{k}", NS)) is not None]
        if not typed:
            raise ConfigError(f"{where}: parameter {name!r}: only Real, Integer, Boolean and "
                              "String values are supported")
        kind, e = typed[0]
        out[name] = _typed(kind, e.get("value"), f"{where}: parameter {name}")
    return out


