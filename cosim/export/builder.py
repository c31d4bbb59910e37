"""Build the project's FMUs: pythonfmu writes the model description, our binary runs them.

pythonfmu 0.7 is used at build time only: it instantiates the FMU class once to write
``modelDescription.xml`` and zips the script and its project files. Its binary is not shipped:
every FMU gets ours instead (:mod:`cosim.export.binary`, sources in ``fmu_shell/binary/``),
which loads in any FMI host, starts the Python the FMU was built with when the host has none
(``resources/python.cfg``), and copies values without Python objects.

pythonfmu writes ``ModelStructure/Outputs`` without dependencies and no
``ModelStructure/InitialUnknowns`` at all, which FMI 2.0 requires for every output with
``initial="calculated"``. :func:`fix_model_description` rewrites the model description: each
output lists the inputs it depends on directly (taken from the FMU module's
``OUTPUT_DEPENDENCIES``; absent means no direct feedthrough, ``dependencies=""``), every output
is an initial unknown, and the ``CoSimulation`` capabilities say what our binary does
(FMU state get/set and serialization where the unit supports it).

Each FMU ships in ``resources/`` its script module, the packages it imports (``plant`` or
``controller``, always ``params``) and the FMU-side runtime ``fmu_shell``. The host needs
nothing prepared: see README "Running our FMUs elsewhere".

A build is skipped when the FMU exists and the SHA-256 of everything that goes into it is the
one recorded beside it (``NAME.fmu.sha256``), so ``make run`` is fast when nothing changed.
"""

from __future__ import annotations

import hashlib
import importlib.util
import logging
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from dataclasses import dataclass
from importlib.metadata import version
from pathlib import Path
from xml.etree import ElementTree as ET

from pythonfmu.builder import FmuBuilder

from cosim.export import binary
from cosim.export.fmi3_description import fmi3_description
from cosim.paths import DEFAULT_FMU3_DIR, DEFAULT_FMU_DIR, ROOT

log = logging.getLogger(__name__)

#: the FMU-side runtime package shipped in every FMU (``import fmu_shell`` in the FMU scripts)
SHELL_PACKAGE = ROOT / "fmu_shell"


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
        Package folders shipped in ``resources/``.
    compiled : tuple of str
        Modules of those packages (``"controller/raibert/core.py"``) compiled with mypyc into
        extension modules shipped beside their sources (see :func:`compile_modules`).
    """

    script: Path
    packages: tuple[Path, ...]
    compiled: tuple[str, ...] = ()

    @property
    def inputs(self) -> list[Path]:
        files = [self.script, Path(__file__), *binary.sources_digest_files(),
                 Path(fmi3_description.__code__.co_filename)]
        for pkg in (SHELL_PACKAGE, *self.packages):
            files += sorted(p for p in pkg.rglob("*") if p.is_file() and _shipped(p))
        return files


#: a package's compiled extension modules for this interpreter (plant/c/_kernels<EXT_SUFFIX>,
#: built by setup.py) ship with it, so they count in the digest
EXT_SUFFIX = sysconfig.get_config_var("EXT_SUFFIX") or ".so"


def _shipped(p: Path) -> bool:
    return "__pycache__" not in p.parts and (p.suffix in {".py", ".toml", ".csv"}
                                             or p.name.endswith(EXT_SUFFIX))


#: every FMU the project builds, by short name (filled from plant/fmus.py, controller/fmus.py)
FMU_SPECS: dict[str, FmuSpec] = {}
#: the unit packages that declare FMUs in their ``fmus.py`` (``FMU_SCRIPTS = {name: file}``)
UNIT_PACKAGES = ("plant", "controller")


def register(name: str, spec: FmuSpec) -> None:
    """Add an FMU to :data:`FMU_SPECS` (used by the controller package and by tests)."""
    FMU_SPECS[name] = spec


#: environment variable: "0" builds every FMU without compiled modules
COMPILE_ENV = "QUADCOSIM_COMPILE"


def compile_enabled() -> bool:
    """Whether FMU builds compile their ``compiled`` modules (:data:`COMPILE_ENV` != "0")."""
    return os.environ.get(COMPILE_ENV, "1").strip() != "0"


def cannot_compile() -> str | None:
    """Why FMU builds here ship plain sources instead of compiled modules, or None."""
    if not compile_enabled():
        return f"{COMPILE_ENV}=0"
    if importlib.util.find_spec("mypyc") is None:
        return "mypyc is not installed (pip install mypy)"
    if not (shutil.which("cc") or shutil.which("gcc")):
        return "no C compiler (cc/gcc) on PATH"
    if not (Path(sysconfig.get_paths()["include"]) / "Python.h").is_file():
        return "no Python.h (the interpreter's development headers)"
    return None


def compile_modules(src: Path, modules: tuple[str, ...]) -> list[Path]:
    """Compile ``modules`` (paths relative to ``src``) with mypyc, in place.

    mypyc turns type-annotated plain Python into C extension modules with the same behaviour
    (the controller's torques are bit-identical,
    ``tests/controller/test_compiled_controller.py``); each
    ``NAME.cpython-311-*.so`` lies beside its ``NAME.py``, so an interpreter of another version
    (or one that cannot load it) imports the source instead. Returns the extension files
    created at the top of ``src`` (mypyc's shared runtime), which must ship at the top of
    ``resources/``.

    Raises
    ------
    BuildError
        If mypyc is not installed or the compilation fails (with its output).
    """
    reason = cannot_compile()
    if reason:
        raise BuildError(reason)
    before = set(src.glob("*.so"))
    env = dict(os.environ, MYPY_CACHE_DIR=str(src.parent / "mypy_cache"))
    proc = subprocess.run([sys.executable, "-m", "mypyc", *modules], cwd=src, env=env,
                          capture_output=True, text=True)
    if proc.returncode != 0:
        tail = "\n".join((proc.stdout + proc.stderr).strip().splitlines()[-15:])
        raise BuildError(f"mypyc failed on {', '.join(modules)}:\n{tail}")
    shutil.rmtree(src / "build", ignore_errors=True)
    for m in modules:
        stem = Path(m).with_suffix("")
        if not list(src.glob(f"{stem}.*.so")):
            raise BuildError(f"mypyc produced no extension module for {m}")
    return sorted(set(src.glob("*.so")) - before)


def _digest(spec: FmuSpec) -> str:
    h = hashlib.sha256()
    h.update(binary.python_record().encode())  # another interpreter: another FMU
    if spec.compiled and cannot_compile() is None:
        h.update(("compiled:" + ",".join(spec.compiled) + ":" + _mypyc_version()).encode())
    for f in spec.inputs:
        h.update(str(f.relative_to(ROOT) if f.is_relative_to(ROOT) else f).encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def _mypyc_version() -> str:
    try:
        return version("mypy")
    except Exception:  # not installed: the build will say so
        return "none"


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
    root.set("generationTool", f"quadcosim (FMU binary fmu_shell/binary; model description "
                               f"by {tool or 'pythonfmu'})")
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


#: FMI versions we build: version -> folder of the default build
FMI_VERSIONS = {"2.0": DEFAULT_FMU_DIR, "3.0": DEFAULT_FMU3_DIR}
#: digest -> a staged FMU (see :func:`_stage`), so the second FMI version reuses the first's
_STAGED: dict[str, tuple[str, dict[str, bytes], str, str]] = {}


def build_fmu(spec: FmuSpec, dest_dir: Path = DEFAULT_FMU_DIR, force: bool = False,
              fmi_version: str = "2.0") -> Path:
    """Build one FMU (FMI ``fmi_version``: "2.0" or "3.0") into ``dest_dir``; skipped if up
    to date. Returns the FMU path.

    The stamp ``dest_dir/.SCRIPT.sha256`` holds the digest of all inputs and the FMU file name.
    """
    if fmi_version not in FMI_VERSIONS:
        raise BuildError(f"FMI version {fmi_version!r}: expected one of {', '.join(FMI_VERSIONS)}")
    dest_dir = Path(dest_dir)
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
        items["modelDescription.xml"] = fmi3_description(items["modelDescription.xml"])
    target = dest_dir / fmu_name
    with tempfile.TemporaryDirectory(prefix="quadcosim_bin_") as tmp:
        try:
            libs = binary.build_binaries(identifier, guid, Path(tmp), fmi_version)
        except binary.BinaryError as exc:
            raise BuildError(f"{spec.script.name}: {exc}") from exc
        for lib in libs:
            items[f"binaries/{binary.PLATFORMS[fmi_version]}/{lib.name}"] = lib.read_bytes()
    part = target.with_suffix(".fmu.part")
    with zipfile.ZipFile(part, "w", compression=zipfile.ZIP_DEFLATED) as zout:
        for name in sorted(items):
            zout.writestr(name, items[name])
    part.replace(target)
    stamp.write_text(f"{recorded_as} {target.name}\n")
    log.info("built %s", target)
    return target


def _stage(spec: FmuSpec) -> tuple[str, dict[str, bytes], str, str]:
    """pythonfmu's FMU of ``spec`` (with compiled modules) without binaries, its FMI 2.0 model
    description completed: ``(file name, {zip member: bytes}, model identifier, GUID)``."""
    deps = _module_attr(spec.script, "OUTPUT_DEPENDENCIES", {})
    fmu_state = bool(_module_attr(spec.script, "CAN_GET_AND_SET_STATE", False))
    with tempfile.TemporaryDirectory(prefix="quadcosim_build_") as tmp:
        tmp = Path(tmp)
        project = []
        for pkg in (SHELL_PACKAGE, *spec.packages):
            clean = tmp / "src" / pkg.name
            shutil.copytree(pkg, clean, ignore=shutil.ignore_patterns(
                "__pycache__", spec.script.name, "binary"))
            project.append(clean)
        if spec.compiled and compile_enabled():  # a failure is logged, not raised
            try:
                project += compile_modules(tmp / "src", spec.compiled)
                log.info("%s: compiled %s", spec.script.name, ", ".join(spec.compiled))
            except BuildError as exc:  # the FMU works without: slower, same results
                log.warning("%s: building without compiled modules: %s",
                            spec.script.name, exc)
        script = tmp / "src" / spec.script.name
        if not script.exists():
            script.parent.mkdir(parents=True, exist_ok=True)  # a spec without packages
            shutil.copy2(spec.script, script)
        try:
            raw = Path(FmuBuilder.build_FMU(
                script, dest=tmp, project_files=project,
                canHandleVariableCommunicationStepSize=True, canGetAndSetFMUstate=fmu_state))
        except Exception as exc:
            raise BuildError(f"pythonfmu failed to build {spec.script}: {exc}") from exc
        with zipfile.ZipFile(raw) as zin:
            items = {i.filename: zin.read(i.filename) for i in zin.infolist()
                     if not i.filename.startswith("binaries/") and not i.is_dir()}
    description = ET.fromstring(items["modelDescription.xml"])
    identifier = description.find("CoSimulation").get("modelIdentifier")
    items["modelDescription.xml"] = fix_model_description(items["modelDescription.xml"], deps,
                                                          fmu_state)
    items["resources/python.cfg"] = binary.python_record().encode()
    return raw.name, items, identifier, description.get("guid")


def build_all(dest_dir: Path = DEFAULT_FMU_DIR, force: bool = False,
              fmi_version: str = "2.0") -> dict[str, Path]:
    """Build every FMU of :data:`FMU_SPECS`; returns ``{short name: path}``."""
    return {name: build_fmu(spec, dest_dir, force, fmi_version)
            for name, spec in FMU_SPECS.items()}


def build_unit(source: Path, dest_dir: Path, fmi_version: str = "2.0",
               force: bool = False) -> Path:
    """Build a user's unit into an FMU in ``dest_dir``: a Python module holding one FMU class
    (a ``pythonfmu.Fmi2Slave``, e.g. on :class:`fmu_shell.BlockSlave`), shipped with our FMU
    binary, ``fmu_shell`` and ``params`` (so it may use ``params.contract``).

    Raises
    ------
    BuildError
        For a missing file or one of another kind, naming it.
    """
    source = Path(source).resolve()
    if not source.is_file():
        raise BuildError(f"{source}: no such file")
    if source.suffix != ".py":
        raise BuildError(f"{source}: expected a Python module (.py) holding one FMU class")
    return build_fmu(FmuSpec(source, (ROOT / "params",)), dest_dir, force, fmi_version)


def _register_units() -> None:
    """Each unit package lists its FMU scripts in ``PACKAGE/fmus.py``; each FMU ships that
    package and ``params``."""
    for pkg in UNIT_PACKAGES:
        path = ROOT / pkg / "fmus.py"
        compiled = _module_attr(path, "FMU_COMPILED", {})
        for name, script in _module_attr(path, "FMU_SCRIPTS", {}).items():
            register(name, FmuSpec(ROOT / pkg / script, (ROOT / pkg, ROOT / "params"),
                                   tuple(compiled.get(name, ()))))


_register_units()
