"""Sanitized copies of the C libraries the package loads into Python, and how a Python process
(a pytest run, a script) takes them instead of the ones ``setup.py`` built:

* the control laws' library ``controller/c/_qclaws`` (ctypes, ``controller/c/binding.py``):
  every ``controller/c/*.c`` with setup.py's ``GCC_FLAGS``;
* the plants' kernels ``plant/c/_kernels`` (a CPython extension module): every ``plant/c/*.c``
  with setup.py's ``PLANT_GCC_FLAGS`` and the same ``PK_SOURCE_DIGEST``;
* the exchange engine ``cosim/master/engine.c`` (ctypes, ``cosim/master/engine.py``): by the
  engine module's own ``build_library`` where it has one, else with the flags of its build.

Each is compiled with :data:`SANITIZE` added (AddressSanitizer and UndefinedBehaviorSanitizer,
every report fatal) or, for a comparison, without (``kind="none"``) into
``build/test-fmu/sanitize/python/``, again only when its sources change. A process loads the
ASan runtime first (``LD_PRELOAD``, :func:`preload_env`) and calls :func:`install` before it
imports the package's C parts: it reads the paths from :data:`ENV` (the pytest plugin
``sanitized_libs_plugin`` does that for a whole pytest run).

The interpreter stays uninstrumented. LeakSanitizer runs at the end with ``lsan_python.supp``,
which names the interpreter and the extension modules it loads only (none of these libraries
allocates: no ``malloc`` in them; the C hosts of the C-law FMUs, the engine and the instance
layer run LeakSanitizer without any suppression).
"""

from __future__ import annotations

import ast
import hashlib
import importlib.machinery
import importlib.util
import os
import subprocess
import sys
import sysconfig
from pathlib import Path

from quadcosim.cosim.paths import ROOT

#: what the sanitized copies add to their build's flags
SANITIZE = ("-g", "-fno-omit-frame-pointer", "-fsanitize=address,undefined",
            "-fno-sanitize-recover=all")
#: environment variables naming the copies a process is to load
ENV = {"qclaws": "QC_SANITIZED_QCLAWS", "kernels": "QC_SANITIZED_KERNELS",
       "engine": "QC_SANITIZED_ENGINE"}
BUILD = ROOT / "build" / "test-fmu" / "sanitize" / "python"
#: the options of a Python process with sanitized libraries: every report fatal
ASAN_OPTIONS = ("detect_leaks=1:abort_on_error=0:exitcode=23:strict_string_checks=1:"
                "detect_stack_use_after_return=1:handle_segv=1")
#: LeakSanitizer's suppressions there: the interpreter's own allocations
SUPPRESSIONS = Path(__file__).with_name("lsan_python.supp")
UBSAN_OPTIONS = "print_stacktrace=1:halt_on_error=1:exitcode=24"


def setup_flags(name: str) -> list[str]:
    """A list of flags as ``setup.py`` writes it (``GCC_FLAGS``, ``PLANT_GCC_FLAGS``): read
    from the file, so that the copies are compiled as the package is."""
    tree = ast.parse((ROOT / "setup.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == name
                                                for t in node.targets):
            return list(ast.literal_eval(node.value))
    raise LookupError(f"setup.py defines no {name}")


def _compile(cmd: list[str], out: Path, inputs: list[Path]) -> Path:
    """``cmd`` (which writes ``out``) unless ``out`` was made by the same command from the same
    inputs."""
    h = hashlib.sha256(" ".join(cmd).encode())
    for p in inputs:
        h.update(p.read_bytes())
    stamp = out.with_name(out.name + ".stamp")
    if out.exists() and stamp.exists() and stamp.read_text() == h.hexdigest():
        return out
    out.parent.mkdir(parents=True, exist_ok=True)
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd[:3])} ... failed:\n{p.stderr[-3000:]}")
    stamp.write_text(h.hexdigest())
    return out


def _cc() -> str:
    from quadcosim.cosim.export.c_unit import c_compiler

    return c_compiler()


def _extra(kind: str) -> list[str]:
    if kind not in ("address", "none"):
        raise ValueError(f"kind {kind!r}: expected 'address' or 'none'")
    return list(SANITIZE) if kind == "address" else ["-g"]


def qclaws(kind: str = "address") -> Path:
    """The control laws' library compiled from ``controller/c/*.c``."""
    src = sorted((ROOT / "controller" / "c").glob("*.c"))
    heads = sorted((ROOT / "controller" / "c").glob("*.h"))
    out = BUILD / f"_qclaws_{kind}.so"
    cmd = [_cc(), *setup_flags("GCC_FLAGS"), *_extra(kind), "-fPIC", "-shared", "-I",
           str(ROOT / "controller" / "c"), "-o", str(out), *map(str, src), "-lm"]
    return _compile(cmd, out, src + heads)


def kernels(kind: str = "address") -> Path:
    """The plants' kernels (the extension module) compiled from ``plant/c/*.c``."""
    from quadcosim.plant.c.source_digest import source_digest

    folder = ROOT / "plant" / "c"
    src = sorted(folder.glob("*.c"))
    heads = sorted(folder.glob("*.h"))
    out = BUILD / kind / f"_kernels{sysconfig.get_config_var('EXT_SUFFIX')}"
    cmd = [_cc(), *setup_flags("PLANT_GCC_FLAGS"), *_extra(kind), "-fPIC", "-shared",
           "-I", str(folder), "-I", sysconfig.get_paths()["include"],
           f'-DPK_SOURCE_DIGEST="{source_digest(folder)}"', "-o", str(out), *map(str, src),
           "-lm"]
    return _compile(cmd, out, src + heads)


def engine(kind: str = "address") -> Path:
    """The exchange engine compiled from ``cosim/master/engine.c``: by ``engine.py``'s
    ``build_library`` where there is one (the library setup.py builds, with its digest)."""
    from quadcosim.cosim.master import engine as eng

    out = BUILD / f"engine_{kind}.so"
    build = getattr(eng, "build_library", None)
    if build is not None:
        source = eng.SOURCE.read_bytes()
        key = hashlib.sha256(source + " ".join(_extra(kind)).encode()).hexdigest()
        stamp = out.with_name(out.name + ".stamp")
        if not (out.exists() and stamp.exists() and stamp.read_text() == key):
            build(out, _extra(kind))
            stamp.write_text(key)
        return out
    cmd = [_cc(), "-O2", "-fPIC", "-shared", "-fvisibility=hidden", *_extra(kind), "-o",
           str(out), str(eng.SOURCE)]
    return _compile(cmd, out, [eng.SOURCE])


def runtime(name: str = "libasan.so") -> str:
    """The path of the C compiler's sanitizer runtime ``name``, or '' if it has none."""
    p = subprocess.run([_cc(), f"-print-file-name={name}"], capture_output=True, text=True)
    path = p.stdout.strip()
    return path if p.returncode == 0 and Path(path).is_file() else ""


def preload_env(libs: dict[str, Path]) -> dict[str, str]:
    """The environment of a Python process that loads the sanitized ``libs`` (keys of
    :data:`ENV`): this one's, the ASan runtime preloaded, the sanitizers' options, no CI flag
    (the process's own skips are the parent's business)."""
    env = {k: v for k, v in os.environ.items() if k != "CI"}
    env.update({"LD_PRELOAD": runtime(), "ASAN_OPTIONS": ASAN_OPTIONS,
                "LSAN_OPTIONS": f"suppressions={SUPPRESSIONS}:exitcode=23",
                "UBSAN_OPTIONS": UBSAN_OPTIONS, "PYTHONFAULTHANDLER": "1"})
    env.update({ENV[k]: str(p) for k, p in libs.items()})
    here = str(Path(__file__).parent)
    env["PYTHONPATH"] = os.pathsep.join([here, *filter(None, [env.get("PYTHONPATH")])])
    return env


def install() -> dict[str, str]:
    """Make this process load the libraries :data:`ENV` names instead of the package's; call it
    before the package's C parts are imported. Returns what was installed (name -> path)."""
    done: dict[str, str] = {}
    path = os.environ.get(ENV["kernels"])
    if path:
        name = "quadcosim.plant.c._kernels"
        if name in sys.modules:
            raise RuntimeError(f"{name} is imported already: install() comes too late")
        loader = importlib.machinery.ExtensionFileLoader(name, path)
        spec = importlib.util.spec_from_file_location(name, path, loader=loader)
        module = importlib.util.module_from_spec(spec)
        loader.exec_module(module)
        sys.modules[name] = module
        done["kernels"] = path
    path = os.environ.get(ENV["qclaws"])
    if path:
        from quadcosim.controller.c import binding

        sanitized = binding.Library(Path(path))  # checked as the package's is
        binding.library = lambda: sanitized  # every law reaches its library through it
        done["qclaws"] = path
    path = os.environ.get(ENV["engine"])
    if path:
        from quadcosim.cosim.master import engine as eng

        if hasattr(eng, "LIBRARY_ENV"):  # engine.py's own way to load another build
            os.environ[eng.LIBRARY_ENV] = path
        else:
            import ctypes

            dll = ctypes.PyDLL(path)
            dll.qc_run.restype = ctypes.c_int
            eng._library = dll
        done["engine"] = path
    return done


def loaded() -> dict[str, list[str]]:
    """The files this process has mapped of the three libraries (``/proc/self/maps``), by
    library, in the order of their addresses."""
    want = {"qclaws": "_qclaws", "kernels": "_kernels", "engine": "engine"}
    out: dict[str, list[str]] = {}
    for line in Path("/proc/self/maps").read_text().splitlines():
        parts = line.split()
        if len(parts) < 6 or ".so" not in parts[5]:
            continue
        for key, stem in want.items():
            if stem in Path(parts[5]).name and parts[5] not in out.get(key, []):
                out.setdefault(key, []).append(parts[5])
    return out
