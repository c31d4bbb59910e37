"""Compile our FMU binary (``fmu_shell/binary/``) for one FMU, and record its Python.

Every FMU we build carries, in ``binaries/linux64/``:

* ``MODEL.so``: the FMI 2.0 co-simulation API (``fmi2.c``; ``fmi3.c`` for FMI 3.0 FMUs, see
  :mod:`cosim.export.fmi3_description`; with ``instance.c``, the state
  machine and value copies, and ``python_start.c``, which finds or starts Python), plain C
  without Python symbols;
  it loads in any host with ``dlopen(path, RTLD_NOW | RTLD_LOCAL)``;
* ``MODEL_python.so``: the bridge to the unit's Python side (``bridge.c``), compiled against
  this interpreter's ``Python.h`` and linked without libpython: ``MODEL.so`` loads it once a
  Python runs in the process (the host's, or the one it started);
* ``MODEL_worker``: the worker process (``worker.c`` with ``python_start.c``, an executable):
  ``MODEL.so`` runs the unit in it, through shared memory (``worker_ipc.h``,
  ``worker_proxy.c``), when the host runs a Python that is not this very build.

and in ``resources/python.cfg`` the interpreter the FMU was built with (:func:`python_record`):
its version, shared libpython, home, executable and site directories. A host without Python
gets that interpreter; ``resources/runtime_build.cfg`` (:func:`runtime_record`) says which
Python host may share it.

Only Linux x86-64 binaries are built (the machine's C compiler, ``$CC`` if set, C99 against the
project's FMI headers in ``fmu_shell/include/``); no other platform's folder is shipped, so a
host elsewhere is told by the FMU's ``binaries/`` what it lacks.

The Python/C interface of the two libraries and ``fmu_shell/host.py`` is defined once, in
``fmu_shell/binary/qc_interface.h``; :func:`write_interface_module` (``python -m
cosim.export.binary``) generates ``fmu_shell/bridge_interface.py`` from it, and
:func:`build_binaries` refuses to build while that module is stale. Tests build the binary
again with :data:`SANITIZE_FLAGS` (AddressSanitizer, UndefinedBehaviorSanitizer and the
allocation-failure hook of ``qc_alloc.h``; ``tests/fmu_shell/sanitize/``).
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import os
import platform
import re
import shutil
import site
import subprocess
import sys
import sysconfig
from pathlib import Path

from quadcosim.cosim.paths import ROOT

#: the C sources of the binary
SOURCES = ROOT / "fmu_shell" / "binary"
#: FMI 2.0 and 3.0 headers: the project's own (written from the standards)
FMI_HEADERS = ROOT / "fmu_shell" / "include"
#: the one definition of the Python/C interface, and the Python module generated from it
INTERFACE_HEADER = SOURCES / "qc_interface.h"
INTERFACE_MODULE = ROOT / "fmu_shell" / "bridge_interface.py"
#: the platform folder of the binaries we build, per FMI version (FMI 3.0 names platform tuples)
PLATFORMS = {"2.0": "linux64", "3.0": "x86_64-linux"}
#: compiled into every FMI entry-point library (the instance core, finding Python, the proxy
#: of the worker process)
COMMON = (SOURCES / "instance.c", SOURCES / "python_start.c", SOURCES / "fmu_location.c",
          SOURCES / "qc_alloc.c", SOURCES / "worker_decide.c", SOURCES / "worker_proxy.c")
#: the worker process (``MODEL_worker``, ``worker_ipc.h``): starts the FMU's Python beside a
#: host whose Python is not the FMU's, and serves the FMU binary's calls
WORKER = (SOURCES / "worker.c", SOURCES / "python_start.c", SOURCES / "fmu_location.c",
          SOURCES / "qc_alloc.c")
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-fvisibility=hidden", "-Wall", "-Wextra",
          "-Wno-unused-parameter")
#: the packages of the unit's runtime a Python host may share only as the very same build,
#: and the core extensions (relative to the package) whose bytes tell it
#: (``resources/runtime_build.cfg``, :func:`runtime_record`)
CORE_EXTENSIONS = {"numpy": ("_core/_multiarray_umath.*.so", "core/_multiarray_umath.*.so"),
                   "exudyn": ("exudynCPP*.so",), "numba": ("_helperlib.*.so",)}
#: flags of a sanitized test build (:func:`build_binaries` ``extra_flags``), with the
#: allocation-failure hook of ``qc_alloc.h``
SANITIZE_FLAGS = ("-O1", "-g", "-fno-omit-frame-pointer", "-fsanitize=address,undefined",
                  "-fno-sanitize-recover=undefined", "-DQC_ALLOC_FAIL_TEST")


class BinaryError(RuntimeError):
    """The FMU binary could not be compiled here."""


def c_compiler() -> str:
    """The C compiler (``$CC``, ``cc`` or ``gcc``), or :class:`BinaryError`."""
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        raise BinaryError("no C compiler (cc or gcc on PATH, or $CC): our FMU binary is built "
                          "from C sources (apt-get install gcc)")
    return cc


def check_platform() -> None:
    """Refuse to build where the binary's folder would not be ``linux64``."""
    if sys.platform != "linux" or platform.machine() not in ("x86_64", "AMD64"):
        raise BinaryError(f"FMU binaries are built for Linux x86-64 only; this is "
                          f"{sys.platform} {platform.machine()}")


def libpython() -> str:
    """The shared libpython of this interpreter ('' if it has none: a static build)."""
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        return ""
    name = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY")
    for folder in (sysconfig.get_config_var("LIBDIR"), Path(sys.base_prefix) / "lib"):
        if folder and (Path(folder) / name).is_file():
            return str(Path(folder) / name)
    return ""


def python_record() -> str:
    """``resources/python.cfg``: the Python this FMU needs (read by ``fmi2.c``)."""
    sites = [p for p in site.getsitepackages() if Path(p).is_dir()]
    lines = [
        "# the Python this FMU was built with: a host without Python starts it, a Python",
        "# host must run this version; site: searched after the host's own packages",
        f"version={sys.version_info.major}.{sys.version_info.minor}",
        f"libpython={libpython()}",
        f"home={sys.base_prefix}",
        f"executable={sys.executable}",
        f"site={':'.join(sites)}",
    ]
    return "\n".join(lines) + "\n"


@functools.lru_cache(maxsize=8)
def runtime_record(carried: frozenset[str] | None = None) -> str:
    """``resources/runtime_build.cfg``: this interpreter's exact ``sys.version`` (what
    ``Py_GetVersion()`` returns) and a SHA-256 of each core extension of
    :data:`CORE_EXTENSIONS` installed here; MODEL.so shares a Python host's runtime only when
    both are the same there (``fmu_shell/binary/worker_decide.h``), else runs the unit in its
    worker process.

    ``carried``: the FMU's member names, when it carries a runtime: only the extensions it
    carries are recorded (one it left out, such as exudyn's module the unit never imports, is
    absent from the FMU's own packages, and a process running the FMU's own runtime must
    still be found to be that very build)."""
    lines = ["# the runtime this FMU was built with: a Python host shares its own with the FMU",
             "# only when it is this very build (fmu_shell/binary/worker_decide.h)",
             f"python={sys.version}"]
    for name, patterns in CORE_EXTENSIONS.items():
        spec = importlib.util.find_spec(name)
        if spec is None or not spec.submodule_search_locations:
            continue
        base = Path(next(iter(spec.submodule_search_locations)))
        for pattern in patterns:
            for f in sorted(base.glob(pattern)):
                rel = f.relative_to(base).as_posix()
                if carried is not None and not any(
                        n.endswith(f"/site-packages/{name}/{rel}") for n in carried):
                    continue
                digest = hashlib.sha256(f.read_bytes()).hexdigest()
                lines.append(f"module={name} {rel} {digest}")
    return "\n".join(lines) + "\n"


def prefix_maps() -> list[str]:
    """``-ffile-prefix-map`` flags: the file names that ``assert`` and ``__FILE__`` put into
    a binary (ours, and those of Python.h's inline functions) name no folder of this machine."""
    maps = {str(ROOT): ".", sys.prefix: "python", sys.base_prefix: "python"}
    return [f"-ffile-prefix-map={k}={v}" for k, v in sorted(maps.items(), key=lambda kv:
                                                             -len(kv[0])) if k not in ("/", "/usr")]


def sources_digest_files() -> list[Path]:
    """The files a build's digest must cover."""
    return [*sorted(SOURCES.glob("*.[ch]")), *sorted(FMI_HEADERS.glob("*.h")), Path(__file__)]


def _compile(out: Path, sources: list[Path], flags: list[str], libs: tuple[str, ...] = (),
             source_dir: Path = SOURCES, shared: bool = True) -> None:
    kind = ("-shared",) if shared else ()
    cmd = [c_compiler(), *CFLAGS, *prefix_maps(), *kind, "-I", str(FMI_HEADERS), "-I",
           str(source_dir), *flags, "-o", str(out), *map(str, sources), *libs]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        names = ", ".join(p.name for p in sources)
        raise BinaryError(f"compiling {names} failed:\n{proc.stderr.strip()[-3000:]}")


#: FMI version -> the entry points of that standard
ENTRY_POINTS = {"2.0": SOURCES / "fmi2.c", "3.0": SOURCES / "fmi3.c"}


def build_binaries(model_identifier: str, guid: str, dest: Path, fmi_version: str = "2.0",
                   extra_flags: tuple[str, ...] = (), source_dir: Path = SOURCES) -> list[Path]:
    """Compile ``MODEL.so`` (FMI ``fmi_version``'s API), ``MODEL_python.so`` and the worker
    executable ``MODEL_worker`` into ``dest``; returns the three paths. ``extra_flags`` go
    after ours (tests: :data:`SANITIZE_FLAGS`);
    ``source_dir``: another copy of ``fmu_shell/binary`` (tests of a changed interface)."""
    check_platform()
    check_interface_module()
    include = sysconfig.get_paths()["include"]
    if not (Path(include) / "Python.h").is_file():
        raise BinaryError(f"no Python.h in {include}: the interpreter's development headers "
                          "are needed to build the FMU binary")
    dest.mkdir(parents=True, exist_ok=True)
    fmu_lib = dest / f"{model_identifier}.so"
    bridge = dest / f"{model_identifier}_python.so"
    quoted = guid.replace("\\", "\\\\").replace('"', '\\"')
    entry = [source_dir / ENTRY_POINTS[fmi_version].name, *(source_dir / p.name for p in COMMON)]
    _compile(fmu_lib, entry,
             [f'-DMODEL_IDENTIFIER="{model_identifier}"', f'-DFMU_GUID="{quoted}"',
              *extra_flags], ("-ldl", "-lpthread", "-lm", "-lrt"), source_dir)
    _compile(bridge, [source_dir / "bridge.c"], ["-I", include, *extra_flags], (), source_dir)
    worker = dest / f"{model_identifier}_worker"
    _compile(worker, [source_dir / p.name for p in WORKER],
             [f'-DMODEL_IDENTIFIER="{model_identifier}"', "-DQC_WORKER_PROCESS", *extra_flags],
             ("-ldl", "-lpthread", "-lrt"), source_dir, shared=False)
    return [fmu_lib, bridge, worker]


# ------------------------------------------------------------------ the Python/C interface
_DEFINE = re.compile(r"^#define QCI_([A-Z0-9_]+) (0x[0-9A-Fa-f]+|[0-9]+)\b", re.M)
_STRUCT = re.compile(r"^typedef struct \{(.*?)^\} (Qci[A-Za-z0-9]+);", re.S | re.M)
_MEMBER = re.compile(r"^\s*(u?int(8|16|32|64))_t (\w+)(?:\[(\d+)\])?;")


def interface_records(header: str) -> dict[str, tuple[int, tuple[tuple[str, int, int], ...]]]:
    """The ``typedef struct {...} QciName;`` records of the interface header: name ->
    ``(size, ((field, offset, bytes), ...))`` with C's alignment of fixed-width integers
    (members of ``uintN_t`` / ``intN_t``, arrays of them, one per line)."""
    records = {}
    for body, name in _STRUCT.findall(header):
        fields, offset, align = [], 0, 1
        for line in body.splitlines():
            line = line.split("/*")[0]
            if not line.strip():
                continue
            m = _MEMBER.match(line)
            if not m:
                raise BinaryError(f"{INTERFACE_HEADER.name}: {name}: member {line.strip()!r} "
                                  "is no fixed-width integer (uintN_t name; or name[k];)")
            width = int(m.group(2)) // 8
            offset = -(-offset // width) * width
            size = width * int(m.group(4) or 1)
            fields.append((m.group(3), offset, size))
            offset += size
            align = max(align, width)
        records[name] = (-(-offset // align) * align, tuple(fields))
    return records


def interface_module_text(header: str) -> str:
    """``fmu_shell/bridge_interface.py`` as generated from the header's text."""
    defines = [(k, int(v, 0)) for k, v in _DEFINE.findall(header)]
    records = interface_records(header)
    for name, (size, _) in records.items():
        declared = dict(defines).get(re.sub(r"(?<!^)(?=[A-Z])", "_", name[3:]).upper() + "_SIZE")
        if declared != size:
            raise BinaryError(f"{INTERFACE_HEADER.name}: {name} is {size} bytes but its _SIZE "
                              f"says {declared}")
    lines = ['"""The Python/C interface of our FMU binary: generated from',
             "``fmu_shell/binary/qc_interface.h`` by",
             "``python -m quadcosim.cosim.export.binary``; do not edit.", "",
             "Every ``#define QCI_<NAME>`` of the header is ``<NAME>`` here; "
             ":data:`RECORDS` holds its",
             "records: name -> ``(size, ((field, offset, bytes), "
             "...))``.", '"""', ""]
    lines += [f"{k} = {v}" for k, v in defines]
    lines += ["", "RECORDS: dict[str, tuple[int, tuple[tuple[str, int, int], ...]]] = {"]
    for name, (size, fields) in records.items():
        lines.append(f"    {name!r}: ({size}, (")
        lines += [f"        {f!r}," for f in fields]
        lines.append("    )),")
    lines.append("}")
    return "\n".join(lines) + "\n"


def check_interface_module() -> None:
    """Refuse to build when ``fmu_shell/bridge_interface.py`` is not what the header makes."""
    want = interface_module_text(INTERFACE_HEADER.read_text())
    have = INTERFACE_MODULE.read_text() if INTERFACE_MODULE.is_file() else ""
    if have != want:
        raise BinaryError(f"{INTERFACE_MODULE} is not generated from the current "
                          f"{INTERFACE_HEADER}: run `python -m quadcosim.cosim.export.binary`")


def write_interface_module() -> Path:
    """(Re)generate ``fmu_shell/bridge_interface.py`` from the header."""
    INTERFACE_MODULE.write_text(interface_module_text(INTERFACE_HEADER.read_text()))
    return INTERFACE_MODULE


if __name__ == "__main__":
    print(write_interface_module())
