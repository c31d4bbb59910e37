"""Build the project's FMUs: the plants as Python FMUs with our binary, the controllers in C.

Two kinds of FMU, one :data:`FMU_SPECS` table (``plant/fmus.py`` and ``controller/fmus.py``
list them) and one entry point, :func:`build_fmu`:

* :class:`FmuSpec` -- a Python FMU class (the plants; your own unit through
  :func:`build_unit`), described below;
* :class:`CUnitSpec` -- a control law in C (``controller/c/``, the table
  ``controller/fmus.py``) in the C-law FMU shell, built by :mod:`cosim.export.c_unit` without
  Python in the FMU, with a binary for every platform this machine has a compiler for
  (:func:`cosim.export.toolchains.unit_targets`: FMI 2.0 ``linux64``, ``win64``; FMI 3.0
  ``x86_64-linux``, ``aarch64-linux``, ``x86_64-windows``); a missing cross compiler leaves its
  platform out with a warning naming the Debian package (:func:`skipped_platforms`).

For a Python FMU, pythonfmu 0.7 is used at build time only: it instantiates the FMU class
once to write ``modelDescription.xml`` and zips the script and its project files. Its binary
is not shipped: every Python FMU gets ours instead (:mod:`cosim.export.binary`, sources in
``fmu_shell/binary/``), which loads in any FMI host, starts the Python the FMU was built with
when the host has none (``resources/python.cfg``), and copies values without Python objects.

pythonfmu writes ``ModelStructure/Outputs`` without dependencies and no
``ModelStructure/InitialUnknowns`` at all, which FMI 2.0 requires for every output with
``initial="calculated"``. :func:`fix_model_description` rewrites the model description: each
output lists the inputs it depends on directly (taken from the FMU module's
``OUTPUT_DEPENDENCIES``; absent means no direct feedthrough, ``dependencies=""``), every output
is an initial unknown, and the ``CoSimulation`` capabilities say what our binary does
(FMU state get/set and serialization where the unit supports it).

Each Python FMU ships under ``resources/quadcosim_<hex>/`` (a name unique to the build,
:mod:`cosim.export.isolate`) its script module, the packages it imports (``plant``, always
``params``) and the FMU-side runtime ``fmu_shell``; ``resources/slavemodule.txt`` names
``quadcosim_<hex>.<script>``. The host needs nothing prepared: see README "Running our FMUs
elsewhere".

A build is skipped when the FMU exists and the SHA-256 of everything that goes into it is the
one recorded beside it (``.SCRIPT.sha256``; C laws: ``.MODEL.cunit.sha256``), so ``make run``
is fast when nothing changed.
"""

from __future__ import annotations

import hashlib
import importlib.util
import logging
import os
import shutil
import sysconfig
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

from pythonfmu.builder import FmuBuilder
from quadcosim.cosim.export import binary, isolate, runtime
from quadcosim.cosim.export.fmi3_description import fmi3_description
from quadcosim.cosim.paths import ROOT, default_fmu_dir

from quadcosim import __version__

log = logging.getLogger(__name__)

#: the FMU-side runtime package shipped in every FMU (``import fmu_shell`` in the FMU scripts)
SHELL_PACKAGE = ROOT / "fmu_shell"
#: the one project package ``fmu_shell`` imports (its parameter files): shipped in every Python
#: FMU too, unless the spec ships a ``params`` of its own
SHELL_NEEDS = ROOT / "params"
#: ``__init__.py`` of a Python FMU's package (``resources/quadcosim_<hex>/``, renamed from the
#: staged ``quadcosim/`` by :mod:`cosim.export.isolate`): the packages it ships live under it
PACKAGE_INIT = '"""The quadcosim packages this FMU runs on (its resources/)."""\n'


class BuildError(RuntimeError):
    """An FMU could not be built."""


@dataclass(frozen=True)
class FmuSpec:
    """What goes into one FMU.

    Attributes
    ----------
    script : Path
        Module holding exactly one ``Fmi2Slave`` subclass (its class name is the model
        identifier and the FMU file name).
    packages : tuple of Path
        Package folders shipped in the FMU's package, besides ``fmu_shell`` and ``params``
        (:attr:`shipped`).
    """

    script: Path
    packages: tuple[Path, ...]

    @property
    def shipped(self) -> tuple[Path, ...]:
        """The package folders the FMU ships: ``fmu_shell``, ``params`` and :attr:`packages`."""
        own = any(p.name == SHELL_NEEDS.name for p in self.packages)
        return (SHELL_PACKAGE, *(() if own else (SHELL_NEEDS,)), *self.packages)

    @property
    def inputs(self) -> list[Path]:
        files = [self.script, Path(__file__), Path(isolate.__file__),
                 *binary.sources_digest_files(), Path(fmi3_description.__code__.co_filename),
                 *runtime.digest_files()]
        for pkg in self.shipped:
            files += sorted(p for p in pkg.rglob("*") if p.is_file() and _shipped(p))
        return files


#: a package's compiled extension modules for this interpreter (plant/c/_kernels<EXT_SUFFIX>,
#: built by setup.py) ship with it, so they count in the digest
EXT_SUFFIX = sysconfig.get_config_var("EXT_SUFFIX") or ".so"


def _shipped(p: Path) -> bool:
    return "__pycache__" not in p.parts and (p.suffix in {".py", ".toml", ".csv"}
                                             or p.name.endswith(EXT_SUFFIX))


@dataclass(frozen=True)
class CUnitSpec:
    """An FMU built from a control law in C: the law's model name, a key of
    :data:`cosim.export.c_unit.LAWS` (``controller/fmus.py``), or ``law`` for one of your own
    (:func:`cosim.export.c_unit.law_from_source`)."""

    model: str
    law: object = None


#: every FMU the project builds, by short name (filled from plant/fmus.py, controller/fmus.py)
FMU_SPECS: dict[str, FmuSpec | CUnitSpec] = {}
#: the unit packages that declare FMUs in their ``fmus.py`` (``FMU_SCRIPTS = {name: file}``,
#: ``FMU_C_LAWS = {name: {"model": ..., ...}}``)
UNIT_PACKAGES = ("plant", "controller")


def register(name: str, spec: FmuSpec | CUnitSpec) -> None:
    """Add an FMU to :data:`FMU_SPECS` (used by the unit packages' tables and by tests)."""
    FMU_SPECS[name] = spec


def _digest(spec: FmuSpec) -> str:
    h = hashlib.sha256()
    h.update(binary.python_record().encode())  # another interpreter: another FMU
    h.update(binary.runtime_record().encode())
    h.update(b"recording" if runtime.recording() else b"bundled")
    for f in spec.inputs:
        h.update(str(f.relative_to(ROOT) if f.is_relative_to(ROOT) else f).encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def _module_attr(script: Path, name: str, default):
    spec = importlib.util.spec_from_file_location(f"_quadcosim_build_{script.stem}", script)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return getattr(mod, name, default)


#: Python's spelling of the special floats -> the XML Schema's (xs:double)
XS_DOUBLE_SPECIALS = {"inf": "INF", "-inf": "-INF", "nan": "NaN"}


def fix_model_description(xml_bytes: bytes, output_dependencies: dict[str, list[str]],
                          fmu_state: bool = False) -> bytes:
    """Return the model description with complete ``Outputs`` and ``InitialUnknowns``.

    Parameters
    ----------
    xml_bytes : bytes
        ``modelDescription.xml`` as written by pythonfmu.
    output_dependencies : dict
        Output name -> names of the inputs it depends on directly. Outputs not listed depend on
        no input.
    fmu_state : bool
        Whether the unit supports FMU state get/set (then serialization too).
    """
    root = ET.fromstring(xml_bytes)
    tool = root.get("generationTool", "")
    root.set("generationTool", f"quadcosim {__version__} (FMU binary fmu_shell/binary; model "
                               f"description by {tool or 'pythonfmu'})")
    cs = root.find("CoSimulation")
    if cs is not None:
        flag = "true" if fmu_state else "false"
        cs.set("canGetAndSetFMUstate", flag)
        cs.set("canSerializeFMUstate", flag)
        cs.set("needsExecutionTool", "false")
        cs.set("canBeInstantiatedOnlyOncePerProcess", "false")
        cs.set("canInterpolateInputs", "false")
        cs.set("maxOutputDerivativeOrder", "0")
        cs.set("providesDirectionalDerivative", "false")
    variables = root.find("ModelVariables").findall("ScalarVariable")
    for v in variables:  # pythonfmu writes Python's spelling; xs:double wants INF, -INF, NaN
        real = v.find("Real")
        start = None if real is None else real.get("start")
        if start in XS_DOUBLE_SPECIALS:
            real.set("start", XS_DOUBLE_SPECIALS[start])
    index = {v.get("name"): i + 1 for i, v in enumerate(variables)}
    outputs = [v for v in variables if v.get("causality") == "output"]
    for name, deps in output_dependencies.items():
        if name not in index:
            raise BuildError(f"OUTPUT_DEPENDENCIES names {name!r}, which is no variable")
        for d in deps:
            if d not in index:
                raise BuildError(f"OUTPUT_DEPENDENCIES: {name!r} depends on unknown {d!r}")
    structure = root.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    if outputs:
        out_node = ET.SubElement(structure, "Outputs")
        init_node = ET.SubElement(structure, "InitialUnknowns")
        for v in outputs:
            name = v.get("name")
            deps = " ".join(str(index[d]) for d in output_dependencies.get(name, []))
            attrs = {"index": str(index[name]), "dependencies": deps}
            ET.SubElement(out_node, "Unknown", attrs)
            ET.SubElement(init_node, "Unknown", {"index": str(index[name])})
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


#: FMI versions we build (their default folders: cosim.paths.default_fmu_dir)
FMI_VERSIONS = ("2.0", "3.0")
#: digest -> a staged FMU (see :func:`_stage`), so the second FMI version reuses the first's
_STAGED: dict[str, tuple[str, dict[str, bytes], str, str]] = {}


def build_fmu(spec: FmuSpec | CUnitSpec, dest_dir: Path | None = None, force: bool = False,
              fmi_version: str = "2.0") -> Path:
    """Build one FMU (FMI ``fmi_version``: "2.0" or "3.0") into ``dest_dir`` (default: that
    version's build/fmu or build/fmu3 of the working directory); skipped if up to date.
    Returns the FMU path.

    A Python FMU's stamp ``dest_dir/.SCRIPT.sha256`` holds the digest of all inputs and the FMU
    file name; a C law's is :func:`cosim.export.c_unit.build_c_unit_fmu`'s.
    """
    if fmi_version not in FMI_VERSIONS:
        raise BuildError(f"FMI version {fmi_version!r}: expected one of {', '.join(FMI_VERSIONS)}")
    dest_dir = Path(dest_dir) if dest_dir is not None else default_fmu_dir(fmi_version)
    dest_dir = runtime.record_dest(dest_dir) if runtime.recording() else dest_dir
    if isinstance(spec, CUnitSpec):
        return _build_c_unit(spec, dest_dir, force, fmi_version)
    dest_dir.mkdir(parents=True, exist_ok=True)
    digest = _digest(spec)
    stamp = dest_dir / f".{spec.script.stem}.sha256"
    recorded_as = f"{digest}-{fmi_version}"
    if not force and stamp.exists():
        recorded, _, fmu_name = stamp.read_text().strip().partition(" ")
        if recorded == recorded_as and (dest_dir / fmu_name).exists():
            log.info("%s is up to date", dest_dir / fmu_name)
            return dest_dir / fmu_name
    if force or digest not in _STAGED:
        _STAGED[digest] = _stage(spec)
    fmu_name, staged, identifier, guid = _STAGED[digest]
    items = dict(staged)
    if fmi_version == "3.0":
        items["documentation/.fmi2.xml"] = items["modelDescription.xml"]  # its variables
        items["modelDescription.xml"] = fmi3_description(items["modelDescription.xml"])
    target = dest_dir / fmu_name
    with tempfile.TemporaryDirectory(prefix="quadcosim_bin_") as tmp:
        try:
            libs = binary.build_binaries(identifier, guid, Path(tmp), fmi_version)
        except binary.BinaryError as exc:
            raise BuildError(f"{spec.script.name}: {exc}") from exc
        for lib in libs:
            items[f"binaries/{binary.PLATFORMS[fmi_version]}/{lib.name}"] = lib.read_bytes()
    runtime.add_documentation(items)  # documentation/index.html, the glibc it needs
    part = target.with_name(f"{target.name}.{os.getpid()}.part")  # builds in parallel: each its own
    with zipfile.ZipFile(part, "w", compression=zipfile.ZIP_DEFLATED) as zout:
        for name in sorted(items):
            zout.writestr(name, items[name])
    part.replace(target)
    stamp.write_text(f"{recorded_as} {target.name}\n")
    log.info("built %s", target)
    return target


def _stage(spec: FmuSpec) -> tuple[str, dict[str, bytes], str, str]:
    """pythonfmu's FMU of ``spec`` without binaries, its FMI 2.0 model description completed:
    ``(file name, {zip member: bytes}, model identifier, GUID)``."""
    deps = _module_attr(spec.script, "OUTPUT_DEPENDENCIES", {})
    fmu_state = bool(_module_attr(spec.script, "CAN_GET_AND_SET_STATE", False))
    with tempfile.TemporaryDirectory(prefix="quadcosim_build_") as tmp:
        tmp = Path(tmp)
        top = tmp / "src" / "quadcosim"  # the project's packages, under its one top-level name
        top.mkdir(parents=True)
        (top / "__init__.py").write_text(PACKAGE_INIT)
        for pkg in spec.shipped:
            shutil.copytree(pkg, top / pkg.name, ignore=shutil.ignore_patterns(
                "__pycache__", spec.script.name, "binary", "cunit", "include", "*.c", "*.h"))
        script = tmp / "src" / spec.script.name
        if not script.exists():
            script.parent.mkdir(parents=True, exist_ok=True)  # a spec without packages
            shutil.copy2(spec.script, script)
        try:  # quadcosim -> quadcosim_<hex>, unique to this build (cosim/export/isolate.py)
            package = isolate.isolate_tree(tmp / "src", script,
                                           isolate.model_class_name(spec.script))
        except isolate.IsolationError as exc:
            raise BuildError(str(exc)) from exc
        try:
            with isolate.build_time_imports(tmp / "src", package, script.stem):
                raw = Path(FmuBuilder.build_FMU(
                    script, dest=tmp, project_files=[tmp / "src" / package],
                    canHandleVariableCommunicationStepSize=True, canGetAndSetFMUstate=fmu_state))
        except Exception as exc:
            raise BuildError(f"pythonfmu failed to build {spec.script}: {exc}") from exc
        with zipfile.ZipFile(raw) as zin:
            items = {i.filename: zin.read(i.filename) for i in zin.infolist()
                     if not i.filename.startswith("binaries/") and not i.is_dir()}
    try:
        isolate.move_script(items, package, script.stem)
    except isolate.IsolationError as exc:
        raise BuildError(f"{spec.script}: {exc}") from exc
    description = ET.fromstring(items["modelDescription.xml"])
    identifier = description.find("CoSimulation").get("modelIdentifier")
    items["modelDescription.xml"] = fix_model_description(items["modelDescription.xml"], deps,
                                                          fmu_state)
    items.update(_runtime(spec, items, identifier))
    items.update(runtime.package_bytecode(items, package))
    # which Python host may share the unit's runtime (fmu_shell/binary/worker_decide.h)
    carried = frozenset(n for n in items if n.startswith("resources/python/")) or None
    items["resources/runtime_build.cfg"] = binary.runtime_record(carried).encode()
    return raw.name, items, identifier, description.get("guid")


def _runtime(spec: FmuSpec, items: dict[str, bytes], identifier: str) -> dict[str, bytes]:
    """The runtime the FMU carries (:mod:`cosim.export.runtime`: ``resources/python/``, its
    ``python.cfg``, ``resources/licenses/``), given the staged FMU's members."""
    module = items["resources/slavemodule.txt"].decode().strip()
    with tempfile.TemporaryDirectory(prefix="quadcosim_probe_") as tmp:
        for name, data in items.items():
            if name.startswith("resources/"):
                (Path(tmp) / name).parent.mkdir(parents=True, exist_ok=True)
                (Path(tmp) / name).write_bytes(data)
        try:
            return runtime.bundle(Path(tmp) / "resources", module, identifier)
        except runtime.BundleError as exc:
            raise BuildError(f"{spec.script.name}: {exc}") from exc


def _build_c_unit(spec: CUnitSpec, dest_dir: Path, force: bool, fmi_version: str) -> Path:
    """A C law's FMU with a binary for every platform this machine can build
    (:func:`cosim.export.toolchains.unit_targets`); each one it cannot is logged as a warning
    naming the Debian package that brings its compiler."""
    from quadcosim.cosim.export import c_unit, toolchains  # the C side, imported when asked for

    targets, skipped = toolchains.unit_targets(fmi_version)
    if not targets:
        raise BuildError(f"{spec.model}: no C compiler for any platform of FMI {fmi_version}: "
                         + "; ".join(skipped))
    for line in skipped:
        log.warning("%s (FMI %s): no binary for %s", spec.model, fmi_version, line)
    try:
        return c_unit.build_c_unit_fmu(spec.model, dest_dir, fmi_version, law=spec.law,
                                       targets=targets, force=force)
    except c_unit.CUnitError as exc:
        raise BuildError(str(exc)) from exc


def skipped_platforms(spec: FmuSpec | CUnitSpec, fmi_version: str) -> list[str]:
    """The platforms :func:`build_fmu` leaves out of this FMU here, one line each with the
    Debian package that brings the missing compiler ([] for a Python FMU: it is built for
    this machine only)."""
    if not isinstance(spec, CUnitSpec):
        return []
    from quadcosim.cosim.export import toolchains

    return toolchains.skipped(fmi_version)


def build_all(dest_dir: Path | None = None, force: bool = False,
              fmi_version: str = "2.0") -> dict[str, Path]:
    """Build every FMU of :data:`FMU_SPECS`; returns ``{short name: path}``."""
    return {name: build_fmu(spec, dest_dir, force, fmi_version)
            for name, spec in FMU_SPECS.items()}


def build_unit(source: Path, dest_dir: Path, fmi_version: str = "2.0",
               force: bool = False, parameters: Path | None = None) -> Path:
    """Build a user's unit into an FMU in ``dest_dir``, one of:

    * a Python module holding one FMU class (a ``pythonfmu.Fmi2Slave``, e.g. on
      :class:`fmu_shell.BlockSlave`), shipped with our FMU binary, ``fmu_shell`` and
      ``params`` (so it may use ``params.contract``);
    * a control law in C (``.c``, implementing ``controller/c/qc_law.h``) with its parameter
      file (``parameters``, default: beside it with ``.toml``), in the C-law FMU shell: an FMU
      without Python, named by the law's ``QcLaw.name``, with a binary for every platform this
      machine can build (docs/controllers-in-c.md).

    Raises
    ------
    BuildError
        For a missing file, one of another kind, or a C law or parameter file that cannot be
        built (naming the file and what is wrong).
    """
    source = Path(source).resolve()
    if not source.is_file():
        raise BuildError(f"{source}: no such file")
    if source.suffix == ".c":
        from quadcosim.cosim.export import c_unit

        try:
            law = c_unit.law_from_source(source, parameters)
        except c_unit.CUnitError as exc:
            raise BuildError(str(exc)) from exc
        return build_fmu(CUnitSpec(law.model, law), dest_dir, force, fmi_version)
    if parameters is not None:
        raise BuildError(f"{source}: a parameter file is given for C laws (.c) only")
    if source.suffix != ".py":
        raise BuildError(f"{source}: expected a Python module (.py) holding one FMU class or "
                         "a control law in C (.c)")
    return build_fmu(FmuSpec(source, (ROOT / "params",)), dest_dir, force, fmi_version)


def _register_units() -> None:
    """Each unit package lists its FMUs in ``PACKAGE/fmus.py``: ``FMU_SCRIPTS`` (Python FMU
    classes; each FMU ships that package and ``params``) and ``FMU_C_LAWS`` (control laws in
    C, by their model names)."""
    for pkg in UNIT_PACKAGES:
        path = ROOT / pkg / "fmus.py"
        for name, script in _module_attr(path, "FMU_SCRIPTS", {}).items():
            register(name, FmuSpec(ROOT / pkg / script, (ROOT / pkg, ROOT / "params")))
        for name, entry in _module_attr(path, "FMU_C_LAWS", {}).items():
            register(name, CUnitSpec(entry["model"]))


_register_units()
