"""The Python runtime a Python-backed FMU carries: ``resources/python/``.

A host without Python starts this runtime (``fmu_shell/binary/python_start.c``, the bridge's
``start``: isolated, home and module search path from ``resources/python.cfg``, every path
there relative to ``resources/``), so the FMU runs where nothing of the build machine is:

* ``python/lib/libpython3.11.so.1.0``: the build interpreter's shared library, its absolute
  RUNPATH taken out (:func:`cosim.export.linkage.strip_absolute_runpath`) and its debug
  information too (``strip --strip-debug``; so the ``lib-dynload`` modules);
* ``python/lib/python3.11/``: the standard-library modules the FMU imports, as ``.pyc``
  compiled with relative source names (``os.py``, ``numpy/__init__.py``), and the
  ``lib-dynload`` extension modules it imports;
* ``python/lib/python3.11/site-packages/``: numpy, exudyn (the modules imported, their
  extension modules, and the ``numpy.libs``/``exudyn.libs`` libraries those need; the
  wheels' own ``$ORIGIN``-relative RUNPATHs stay).

What is imported is not guessed: the union of

1. :data:`MANIFEST` (its stdlib modules, and those of each site package the unit imports at
   all: :func:`select`), recorded over the FMU test table, error paths included, by
   ``python -m quadcosim.cosim.export.runtime record`` (:func:`record`: the tests run with
   FMUs whose ``python.cfg`` points at the build interpreter and venv, and whose Python side
   writes every module imported to ``build/runtime-record/``), and
2. what the unit's module imports when it is instantiated, initialized and stepped once
   (:func:`unit_imports`, at build time, in a fresh interpreter).

Each file of the runtime is cached under ``build/runtime/files/`` (keyed by its source's path,
size and time, this module and the interpreter), so a second build compiles nothing, whichever
unit it is for.
:func:`licenses` gives the licence texts of what is bundled (``resources/licenses/``).
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import py_compile
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path

from quadcosim.cosim import paths
from quadcosim.cosim.export import linkage
from quadcosim.cosim.paths import ROOT

log = logging.getLogger(__name__)

#: the recorded module list (tracked): ``ROOT-NAME relative/path`` lines
MANIFEST = Path(__file__).with_name("runtime_manifest.txt")
#: where recording FMUs write what they import (one file per process)
RECORD_DIR = ROOT / "build" / "runtime-record"
#: a recording build: set by :func:`record` for the tests it runs (value: RECORD_DIR)
RECORD_ENV = "QUADCOSIM_RUNTIME_RECORD"
#: the file in a recording FMU's resources/ naming the folder to write to
RECORD_FILE = "import_record.txt"


def cache_dir() -> Path:
    """The cached runtime trees: ``build/runtime/`` of the working directory."""
    return paths.build_dir() / "runtime"

#: the runtime's folder under resources/
RUNTIME = "python"
#: the tests whose FMU runs are recorded (the FMU test table: hosts without Python, and the
#: worker process that runs the bundled runtime for a Python host of another build)
RECORDED_TESTS = ("tests/fmu_shell/test_fmu_binary.py", "tests/cosim/interop/test_libcosim.py",
                  "tests/cosim/export/test_runtime.py", "tests/fmu_shell/test_worker.py",
                  "tests/fmu_shell/test_foreign_host.py")

#: top-level packages an FMU ships in resources/ itself (pythonfmu adds its own)
SHIPPED_ELSEWHERE = {"pythonfmu", "quadcosim"}

VERSION = f"{sys.version_info.major}.{sys.version_info.minor}"
LIBDIR_NAME = f"lib/python{VERSION}"


class BundleError(RuntimeError):
    """The runtime could not be bundled."""


def roots() -> dict[str, Path]:
    """Where the modules come from, by the name the manifest uses."""
    paths = sysconfig.get_paths()
    out = {"stdlib": Path(paths["stdlib"]).resolve(),
           "site": Path(paths["purelib"]).resolve()}
    if Path(paths["platlib"]).resolve() != out["site"]:
        out["platsite"] = Path(paths["platlib"]).resolve()
    return out


#: where each root goes under resources/python/
def _dest(root: str) -> str:
    return LIBDIR_NAME if root == "stdlib" else f"{LIBDIR_NAME}/site-packages"


def relative_entry(path: str | os.PathLike) -> tuple[str, str] | None:
    """``(root name, path relative to it)`` of a module file, or None when it is none of the
    roots' (the FMU's own resources, a frozen module) or a site-packages file outside the
    third-party runtime (the project itself ships in resources/quadcosim/)."""
    p = Path(path).resolve()
    best = None
    for name, root in roots().items():
        if p.is_relative_to(root) and (best is None or len(root.parts) > len(best[1].parts)):
            best = (name, root)
    if best is None:
        return None
    name, root = best
    rel = p.relative_to(root).as_posix()
    if name == "stdlib" and rel.startswith("site-packages/"):
        return None
    if name != "stdlib" and rel.split("/")[0] in SHIPPED_ELSEWHERE | {"_distutils_hack"}:
        return None
    if "__editable__" in rel:
        return None
    return name, rel


def module_files(names: list[str]) -> set[tuple[str, str]]:
    """The manifest entries of the modules named (found by this interpreter's import
    system; names it cannot find, e.g. an error path's failed import, are left out)."""
    import importlib.util

    out = set()
    for name in sorted(set(names)):
        try:
            spec = importlib.util.find_spec(name)
        except (ImportError, ValueError, AttributeError):
            continue
        if spec is None or not spec.origin:
            continue
        origin = spec.origin
        if origin == "frozen":  # its file still marks the stdlib (the start looks for os)
            stem = roots()["stdlib"] / name.replace(".", "/")
            origin = next((str(c) for c in (stem.with_suffix(".py"), stem / "__init__.py")
                           if c.is_file()), "")
        if not os.path.isfile(origin):
            continue
        entry = relative_entry(origin)
        if entry:
            out.add(entry)
    return out


def _distribution(root: str, rel: str) -> str:
    """The site-packages top-level name of an entry ("" for the stdlib)."""
    return "" if root == "stdlib" else rel.split("/")[0].removesuffix(".py")


def select(manifest: set[tuple[str, str]], unit: set[tuple[str, str]]) -> set[tuple[str, str]]:
    """What a unit's runtime holds: what its module imports at build time, the recorded
    stdlib modules, and the recorded modules of each site package the unit imports at all
    (a controller that never imports exudyn carries none of it)."""
    used = {_distribution(r, p) for r, p in unit}
    return unit | {e for e in manifest if _distribution(*e) in used}


def read_manifest(path: Path = MANIFEST) -> set[tuple[str, str]]:
    """The recorded entries; a line that is none gets an error naming file and line."""
    out = set()
    if not path.is_file():
        return out
    for n, line in enumerate(path.read_text().splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        root, _, rel = line.partition(" ")
        if root not in ("stdlib", "site", "platsite") or not rel or rel.startswith("/"):
            raise BundleError(f"{path}:{n}: {line!r}: expected 'stdlib|site PATH' with PATH "
                                "relative to the root")
        out.add((root, rel))
    return out


def write_manifest(entries: set[tuple[str, str]], path: Path = MANIFEST) -> Path:
    head = ["# The modules a Python-backed FMU imports over the FMU test table (error paths",
            "# included), relative to the build interpreter's stdlib or site-packages.",
            "# Generated by `python -m quadcosim.cosim.export.runtime record`; do not edit."]
    path.write_text("\n".join(head + [f"{r} {p}" for r, p in sorted(entries)]) + "\n")
    return path


# ------------------------------------------------------------------ what the unit imports
_UNIT_DRIVER = r"""
import json, sys
resources, module, cls = sys.argv[1:4]
sys.path[:0] = [resources]
package = module.partition(".")[0] if "." in module else "quadcosim"
host = __import__(package + ".fmu_shell.host", fromlist=["host"])
klass = host.load_slave_class(resources, module, cls)
h = host.SlaveHost(klass, "runtime-probe", resources, False)
h.tables()
try:  # initialized and one step at its start values: the imports of a first step
    h.setup_experiment(0.0, 1.0, 1.0, 0.0, 0.0)
    h.enter_initialization_mode()
    h.exit_initialization_mode()
    h.slave.do_step(0.0, 1e-3)
except Exception:  # a unit that cannot step alone: what it imported so far counts
    pass
names = sorted(sys.modules)
print(json.dumps(names))
"""


def unit_imports(resources: Path, module: str, cls: str) -> set[tuple[str, str]]:
    """What the unit's module imports, with the unit instantiated, initialized at its start
    values and stepped once (1 ms; a failure there is ignored), in a fresh interpreter
    (``-I -S``: no site, no environment) whose path is ``resources`` and this interpreter's
    stdlib and site-packages (no ``.pth`` file runs: the project comes from ``resources``)."""
    base = roots()
    path = [str(resources), str(base["stdlib"]), str(base["stdlib"] / "lib-dynload"),
            *(str(p) for k, p in base.items() if k != "stdlib")]
    code = "import sys; sys.path[:] = " + repr(path) + "\n" + _UNIT_DRIVER
    proc = subprocess.run([sys.executable, "-I", "-S", "-c", code, str(resources), module, cls],
                          capture_output=True, text=True, timeout=600, cwd=resources)
    if proc.returncode != 0:
        raise BundleError(f"instantiating {module}.{cls} to see what it imports failed:\n"
                            f"{proc.stderr.strip()[-3000:]}")
    return module_files(json.loads(proc.stdout.strip().splitlines()[-1]))


# ------------------------------------------------------------------ the tree
def clean_elf(path: Path) -> bytes:
    """An ELF file as an FMU ships it: without debug information (its DWARF names the build's
    folders) and without absolute RUNPATH entries."""
    strip = shutil.which("strip")
    if not strip:
        raise BundleError(f"{path}: no `strip` on PATH to take its debug information out "
                            "(apt-get install binutils)")
    with tempfile.TemporaryDirectory(prefix="quadcosim_strip_") as tmp:
        out = Path(tmp) / path.name
        proc = subprocess.run([strip, "--strip-debug", "-o", str(out), str(path)],
                              capture_output=True, text=True)
        if proc.returncode != 0:
            raise BundleError(f"{path}: strip --strip-debug failed: {proc.stderr.strip()}")
        return linkage.strip_absolute_runpath(out.read_bytes(), str(path))


def libpython() -> Path:
    from quadcosim.cosim.export import binary

    lib = binary.libpython()
    if not lib:
        raise BundleError(f"{sys.executable}: this Python has no shared libpython (built "
                            "without --enable-shared): an FMU cannot carry it")
    return Path(lib)


def _package_inits(entries: set[tuple[str, str]]) -> set[tuple[str, str]]:
    """Every package ``__init__`` above an entry (a parent package is always imported)."""
    out = set(entries)
    base = roots()
    for root, rel in entries:
        parts = rel.split("/")[:-1]
        for k in range(1, len(parts) + 1):
            init = "/".join(parts[:k]) + "/__init__.py"
            if (base[root] / init).is_file():
                out.add((root, init))
    return out


#: modules left out although imported, with the reason: their import fails and the importer
#: takes its fallback
LEFT_OUT = {
    "lib-dynload/_hashlib": "OpenSSL's libcrypto and its configuration file: hashlib falls "
                            "back to its own sha512 and blake2 modules (random's seeding)",
}

#: stdlib packages shipped whole: the codec of the host's locale (the filesystem encoding
#: the interpreter starts with) cannot be known at build time
WHOLE_PACKAGES = ("encodings",)


#: lib-dynload modules always shipped: hashlib's own hash functions, which it imports in
#: place of the left-out _hashlib (else it logs an error for each missing one when imported)
BUILTIN_HASHES = ("_md5", "_sha1", "_sha256", "_sha3", "_sha512", "_blake2")


def always() -> set[tuple[str, str]]:
    """What every runtime holds whatever was recorded."""
    stdlib = roots()["stdlib"]
    out = {("stdlib", p.relative_to(stdlib).as_posix()) for pkg in WHOLE_PACKAGES
           for p in (stdlib / pkg).rglob("*.py")}
    suffix = sysconfig.get_config_var("EXT_SUFFIX") or ".so"
    for name in BUILTIN_HASHES:
        if (stdlib / "lib-dynload" / f"{name}{suffix}").is_file():
            out.add(("stdlib", f"lib-dynload/{name}{suffix}"))
    return out


def _code_digest() -> str:
    """What every cached file depends on besides its source: this module, the ELF editor,
    the interpreter."""
    h = hashlib.sha256()
    h.update(Path(__file__).read_bytes())
    h.update(Path(linkage.__file__).read_bytes())
    h.update(f"{sys.version}\n{libpython()}\n".encode())
    return h.hexdigest()


def _cached(src: Path, kind: str, rel: str, code: str) -> bytes:
    """``src`` as the runtime holds it (``kind``: "pyc" compiled with the relative name
    ``rel``, "strip" an ELF file without debug information, "wheel" as the wheel has it but
    an absolute RUNPATH), from the file cache under ``build/runtime/files/`` (keyed by the
    source's path, size and time and :func:`_code_digest`) or made now and cached."""
    st = src.stat()
    key = hashlib.sha256(f"{code} {kind} {rel} {src} {st.st_size} {st.st_mtime_ns}".encode())
    cached = cache_dir() / "files" / key.hexdigest()[:32]
    if cached.is_file():
        return cached.read_bytes()
    with tempfile.TemporaryDirectory(prefix="quadcosim_rt_") as tmp:
        if kind == "pyc":
            out = Path(tmp) / "m.pyc"
            py_compile.compile(str(src), cfile=str(out), dfile=rel, doraise=True,
                               invalidation_mode=py_compile.PycInvalidationMode.UNCHECKED_HASH)
            data = out.read_bytes()
        elif kind == "strip":
            data = clean_elf(src)
        else:
            data = src.read_bytes()
            if data[:4] == b"\x7fELF":
                data = linkage.strip_absolute_runpath(data, str(src))
    cached.parent.mkdir(parents=True, exist_ok=True)
    part = cached.with_suffix(f".part{os.getpid()}")
    part.write_bytes(data)
    part.replace(cached)  # atomic: complete or absent
    return data


def package_bytecode(items: dict[str, bytes], package: str) -> dict[str, bytes]:
    """Compiled modules of the FMU's own package: for every ``resources/PACKAGE/**.py`` of
    ``items`` its ``__pycache__/NAME.cpython-3X.pyc``, checked-hash (PEP 552: valid whatever
    the extracted files' times, recompiled by Python only if the source beside it changes),
    with the name relative to ``resources/``. Without them every process that loads the FMU
    compiles its 40 modules again (about 0.25 s here), the FMU's folder being no place to
    write them."""
    prefix = f"resources/{package}/"
    out: dict[str, bytes] = {}
    with tempfile.TemporaryDirectory(prefix="quadcosim_pyc_") as tmp:
        src, pyc = Path(tmp) / "m.py", Path(tmp) / "m.pyc"
        for name in sorted(items):
            if not (name.startswith(prefix) and name.endswith(".py")):
                continue
            src.write_bytes(items[name])
            rel = name[len("resources/"):]
            py_compile.compile(str(src), cfile=str(pyc), dfile=rel, doraise=True,
                               invalidation_mode=py_compile.PycInvalidationMode.CHECKED_HASH)
            folder, _, file = name.rpartition("/")
            tag = sys.implementation.cache_tag
            out[f"{folder}/__pycache__/{file[:-3]}.{tag}.pyc"] = pyc.read_bytes()
    return out


def runtime_files(entries: set[tuple[str, str]]) -> dict[str, bytes]:
    """The runtime folder's files (path under ``resources/python/`` -> bytes) for these
    manifest entries: libpython, the entries (``.py`` as ``.pyc``; extension modules of the
    interpreter without debug information, the wheels' as they are; absolute RUNPATHs out)
    and the libraries of the wheels' ``*.libs`` folders their extension modules need
    (``$ORIGIN``-relative RUNPATHs), transitively. Each file comes from the file cache when
    its source is unchanged, so a second build compiles nothing."""
    entries = {(r, p) for r, p in _package_inits(entries | always())
               if not any(p.startswith(k) for k in LEFT_OUT)}
    base = roots()
    missing = {(r, p) for r, p in entries if not (base[r] / p).is_file()}
    if missing:  # another numpy or exudyn than the recording's: what the unit imports counts
        log.warning("%s: %d recorded modules are not in this interpreter (%s, ...); left out "
                    "(record again with `python -m quadcosim.cosim.export.runtime record`)",
                    MANIFEST.name, len(missing), " ".join(sorted(missing)[0]))
        entries -= missing
    code = _code_digest()
    lib = libpython()
    out = {f"lib/{lib.name}": _cached(lib, "strip", lib.name, code)}  # 23 MB -> 6.5 MB
    for root, rel in sorted(entries):
        src = base[root] / rel
        dest = f"{_dest(root)}/{rel}"
        if src.suffix == ".py":
            out[dest[:-3] + ".pyc"] = _cached(src, "pyc", rel, code)
        else:  # the interpreter's build loses its debug information; the wheels' files stay
            out[dest] = _cached(src, "strip" if root == "stdlib" else "wheel", rel, code)
    libs = {p.name: p for d in base["site"].glob("*.libs") for p in d.iterdir() if p.is_file()}
    todo = [name for name, data in out.items() if data[:4] == b"\x7fELF"]
    while todo:
        name = todo.pop()
        for needed in linkage.read_elf_bytes(out[name], name).needed:
            src = libs.get(needed)
            dest = None if src is None else \
                f"{LIBDIR_NAME}/site-packages/{src.parent.name}/{needed}"
            if dest and dest not in out:
                out[dest] = _cached(src, "wheel", needed, code)
                todo.append(dest)
    return out


def cfg_text() -> str:
    """``resources/python.cfg`` of an FMU carrying the runtime: paths relative to
    ``resources/``."""
    lib = libpython().name
    stdlib = f"{RUNTIME}/{LIBDIR_NAME}"
    lines = [
        "# the Python runtime this FMU carries (resources/python/): a host without Python",
        "# starts it isolated; every path is relative to resources/",
        f"version={VERSION}",
        f"libpython={RUNTIME}/lib/{lib}",
        f"home={RUNTIME}",
        f"executable={RUNTIME}/bin/python{VERSION}",
        f"path=.:{stdlib}:{stdlib}/lib-dynload:{stdlib}/site-packages",
        f"site={stdlib}/site-packages",
    ]
    return "\n".join(lines) + "\n"


def record_cfg_text() -> str:
    """``python.cfg`` of a recording build: the build interpreter's stdlib and site-packages,
    isolated and without site (as the bundled runtime runs), and absolute."""
    from quadcosim.cosim.export import binary

    base = roots()
    stdlib = base["stdlib"]
    site = ":".join(str(p) for k, p in base.items() if k != "stdlib")
    lines = [f"version={VERSION}", f"libpython={binary.libpython()}",
             f"home={sys.base_prefix}", f"executable={sys.executable}",
             f"path=.:{stdlib}:{stdlib}/lib-dynload:{site}", f"site={site}"]
    return "\n".join(lines) + "\n"


def digest_files() -> list[Path]:
    """The files an FMU's build digest covers for its runtime."""
    files = [Path(__file__), MANIFEST, Path(linkage.__file__), ROOT / "LICENSE",
             Path(__file__).with_name("fmu_docs.py"), ROOT / "docs" / "contract.md"]
    return [f for f in files if f.is_file()]  # an installed package has no docs/, no LICENSE


def our_license() -> bytes:
    """The project's licence: the checkout's LICENSE, else the installed distribution's."""
    if (ROOT / "LICENSE").is_file():
        return (ROOT / "LICENSE").read_bytes()
    from importlib import metadata

    try:
        dist = metadata.distribution("quadcosim")
    except metadata.PackageNotFoundError:
        dist = None
    for name in ("licenses/LICENSE", "LICENSE"):
        text = dist.read_text(name) if dist else None
        if text:
            return text.encode()
    raise BundleError(f"{ROOT / 'LICENSE'}: the project's licence is missing (nor is it in the "
                      "installed distribution's metadata)")


def recording() -> bool:
    """Whether this build records imports (:func:`record` runs the tests so)."""
    return bool(os.environ.get(RECORD_ENV))


def record_dest(dest_dir: Path) -> Path:
    """Where a recording build puts an FMU meant for ``dest_dir``: under :data:`RECORD_DIR`,
    so the shared build folders never hold FMUs that name this machine's paths."""
    dest_dir = Path(dest_dir).resolve()
    rel = dest_dir.relative_to(ROOT) if dest_dir.is_relative_to(ROOT) else Path(
        *dest_dir.parts[1:])
    return RECORD_DIR / "fmus" / rel


def bundle(resources: Path, module: str, cls: str) -> dict[str, bytes]:
    """The zip members a Python-backed FMU gets for its runtime, given its staged
    ``resources`` folder: ``resources/python/...``, ``resources/python.cfg`` and the licences.
    A recording build gets no runtime, a ``python.cfg`` pointing at this interpreter and
    :data:`RECORD_FILE`."""
    if recording():
        RECORD_DIR.mkdir(parents=True, exist_ok=True)
        return {"resources/python.cfg": record_cfg_text().encode(),
                f"resources/{RECORD_FILE}": f"{RECORD_DIR}\n".encode()}
    entries = select(read_manifest(), unit_imports(resources, module, cls))
    files = runtime_files(entries)
    items = {f"resources/{RUNTIME}/{name}": data for name, data in sorted(files.items())}
    for p in sorted(resources.rglob("*")):  # the project's compiled modules (plant/c/_kernels)
        if p.is_file() and p.read_bytes()[:4] == b"\x7fELF":
            items[f"resources/{p.relative_to(resources).as_posix()}"] = clean_elf(p)
    items["resources/python.cfg"] = cfg_text().encode()
    site = f"{LIBDIR_NAME}/site-packages/"
    tops = {n[len(site):].split("/")[0].removesuffix(".pyc").split(".")[0] for n in files
            if n.startswith(site)}
    items.update({f"resources/licenses/{k}": v for k, v in licenses(tops).items()})
    return items


def glibc_of(items: dict[str, bytes]) -> str:
    """The oldest glibc the FMU's ELF members need (the highest GLIBC_ symbol version over
    all of them), e.g. "2.35"."""
    links = [linkage.read_elf_bytes(data, name) for name, data in items.items()
             if data[:4] == b"\x7fELF"]
    return ".".join(map(str, linkage.glibc_needed(links)))


def system_libraries(items: dict[str, bytes]) -> list[str]:
    """The shared libraries the FMU's ELF members need that it does not carry: what the
    target system must have (glibc's libc, libm, ... and, for exudyn, libstdc++ and libGL)."""
    links = [linkage.read_elf_bytes(d, n) for n, d in items.items() if d[:4] == b"\x7fELF"]
    carried = {n.rsplit("/", 1)[-1] for n in items}
    return sorted({lib for link in links for lib in link.needed} - carried)


def add_documentation(items: dict[str, bytes]) -> None:
    """``documentation/index.html`` (:mod:`cosim.export.fmu_docs`) from the FMU's members,
    its binaries included."""
    from quadcosim.cosim.export import fmu_docs

    size = sum(len(v) for k, v in items.items() if k.startswith(f"resources/{RUNTIME}/"))
    note = (f"It carries its Python runtime in resources/{RUNTIME}/ (CPython {VERSION}, numpy, "
            f"exudyn; {size / 1e6:.0f} MB unzipped)." if size else "")
    description = items.get("documentation/.fmi2.xml", items["modelDescription.xml"])
    items["documentation/index.html"] = fmu_docs.index_html(description, glibc_of(items), note,
                                                             system_libraries(items))
    items.pop("documentation/.fmi2.xml", None)


# ------------------------------------------------------------------ licences
def _dist_info(site: Path, top: str) -> Path | None:
    """The ``*.dist-info`` folder of the distribution that installed top-level ``top``."""
    for info in sorted(site.glob("*.dist-info")):
        tops = info / "top_level.txt"
        names = tops.read_text().split() if tops.is_file() else []
        if top in names or info.name.split("-")[0].lower() == top.lower():
            return info
    return None


def licenses(tops: set[str]) -> dict[str, bytes]:
    """Licence texts of everything an FMU carries (ours, CPython's, and those of the
    distributions of the site packages ``tops`` it carries): ``name -> text`` (file names
    under ``resources/licenses/``)."""
    out = {"quadcosim-LICENSE.txt": our_license()}
    cpython = Path(sysconfig.get_paths()["stdlib"]) / "LICENSE.txt"
    if not cpython.is_file():
        raise BundleError(f"{cpython}: CPython's licence is missing")
    out["CPython-LICENSE.txt"] = cpython.read_bytes()
    site = roots()["site"]
    for top in sorted(t for t in tops if not t.endswith(".libs")):
        info = _dist_info(site, top)
        found = [] if info is None else sorted(
            p for p in info.rglob("*") if p.is_file() and (
                "licenses" in p.relative_to(info).parts or p.name.upper().startswith(
                    ("LICENSE", "LICENCE", "COPYING"))))
        if not found:
            raise BundleError(f"{site}: no licence text of the distribution of {top!r}, which "
                              "the FMU would carry (its *.dist-info has no licenses/ or LICENSE)")
        for p in found:
            rel = p.relative_to(info).as_posix().removeprefix("licenses/").replace("/", "-")
            out[f"{top}-{rel}"] = p.read_bytes()
    return out


# ------------------------------------------------------------------ recording
def record(pytest_args: tuple[str, ...] = ()) -> Path:
    """Run the FMU test table with recording FMUs and write :data:`MANIFEST`: every module
    the FMUs' Python imported in a host without Python, error paths included."""
    RECORD_DIR.mkdir(parents=True, exist_ok=True)
    for old in RECORD_DIR.glob("*.txt"):  # the recording FMUs under fmus/ stay (digest-keyed)
        old.unlink()
    env = dict(os.environ, **{RECORD_ENV: str(RECORD_DIR)})
    tests = [str(ROOT / t) for t in RECORDED_TESTS if (ROOT / t).is_file()]
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           *tests, *pytest_args], env=env, cwd=ROOT)
    partial = proc.returncode != 0 or bool(pytest_args)
    names = set()
    for f in RECORD_DIR.glob("*.txt"):
        names.update(n for n in f.read_text().split() if n)
    if not names:
        raise BundleError(f"{RECORD_DIR}: no FMU wrote what it imported")
    entries = module_files(sorted(names))
    old = read_manifest()
    if partial:  # a part of the table ran: what it recorded is added, nothing is dropped
        print(f"warning: not the whole table passed (pytest exit {proc.returncode}, arguments "
              f"{list(pytest_args)}): {len(entries - old)} modules added, none dropped",
              file=sys.stderr)
        entries |= old
    else:
        print(f"{len(entries - old)} modules added, {len(old - entries)} dropped")
    return write_manifest(entries)


if __name__ == "__main__":
    if sys.argv[1:2] != ["record"]:
        sys.exit("usage: python -m quadcosim.cosim.export.runtime record [pytest args]")
    print(record(tuple(sys.argv[2:])))
