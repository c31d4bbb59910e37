"""The master's plain C libraries: compiled into the package at install time, loaded by ctypes.

A plain library is a shared library without a Python module init function (the exchange
engine, ``cosim/master/engine.c``). ``setup.py`` compiles each one (its ``PLAIN_LIBRARIES``)
into the package beside its sources as ``STEM<EXT_SUFFIX>``: ``pip install .`` puts it in the
wheel, ``pip install -e .`` builds it in place. Nothing is compiled at run time, and a missing
library is an error naming the file and how to build it (:func:`library_path`).

Each library is compiled with :data:`GCC_FLAGS` (``setup.py`` reads them from here) and with
``QC_SOURCE_DIGEST`` defined as the SHA-256 of its sources (:func:`source_digest`), which it
returns from a function; :func:`check_source_digest` refuses a library built from other
sources than the ones shipped beside it (an edited checkout that was not rebuilt).

:func:`build_library` compiles the same sources with ``$CC`` (or ``cc``) and any flags into a
folder of the caller's: the sanitized builds of the tests (AddressSanitizer,
UndefinedBehaviorSanitizer) use it.

Plain Python and the standard library only: ``setup.py`` loads this file by path, before the
package is built.
"""

from __future__ import annotations

import ctypes
import hashlib
import importlib.machinery
import os
import shutil
import subprocess
from collections.abc import Sequence
from pathlib import Path

#: C99, no contraction into fused multiply-adds, strict warnings (MSVC: setup.py's /fp:precise)
GCC_FLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-fno-fast-math", "-Wall", "-Wextra",
             "-pedantic", "-Wconversion")
#: the macro that carries the sources' digest into a library
DIGEST_MACRO = "QC_SOURCE_DIGEST"
#: how to build the libraries in a checkout
REBUILD = "rebuild the package: `pip install -e .` in a checkout (or `python setup.py " \
          "build_ext --inplace`), `pip install .` for an installed one"


class NativeLibraryError(RuntimeError):
    """A plain C library of the package is missing, cannot be loaded or is not the one its
    sources describe."""


def source_digest(sources: Sequence[Path]) -> str:
    """SHA-256 over the names and bytes of ``sources``, in the order given."""
    h = hashlib.sha256()
    for p in sources:
        h.update(Path(p).name.encode() + b"\0")
        h.update(Path(p).read_bytes())
        h.update(b"\0")
    return h.hexdigest()


def library_path(folder: Path, stem: str) -> Path:
    """``folder/STEM<EXT_SUFFIX>`` as ``setup.py`` built it.

    Raises
    ------
    NativeLibraryError
        If there is none (the package was installed without its build step).
    """
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        p = Path(folder) / f"{stem}{suffix}"
        if p.is_file():
            return p
    raise NativeLibraryError(
        f"the C library {stem} is not built: no {stem}"
        f"{importlib.machinery.EXTENSION_SUFFIXES[0]} in {folder}; {REBUILD}")


def check_source_digest(lib: ctypes.CDLL, symbol: str, path: Path,
                        sources: Sequence[Path]) -> None:
    """Refuse ``lib`` (loaded from ``path``) when ``symbol()`` (a ``const char *``) is not
    :func:`source_digest` of ``sources``."""
    fn = getattr(lib, symbol)
    fn.restype, fn.argtypes = ctypes.c_char_p, []
    built = (fn() or b"").decode()
    expected = source_digest(sources)
    if built != expected:
        names = ", ".join(Path(s).name for s in sources)
        raise NativeLibraryError(
            f"{path} was built from other sources than {names} beside it (its digest "
            f"{built[:12] or 'none'}, theirs {expected[:12]}); {REBUILD}")


def c_compiler() -> str:
    """``$CC``, else ``cc`` or ``gcc`` on PATH."""
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        raise NativeLibraryError("no C compiler ($CC, cc or gcc on PATH)")
    return cc


def build_library(sources: Sequence[Path], out: Path, extra_flags: Sequence[str] = (),
                  cc: str | None = None, flags: Sequence[str] = GCC_FLAGS) -> Path:
    """Compile ``sources`` into the shared library ``out`` as ``setup.py`` does (``flags``,
    the digest macro, ``-fPIC -shared``, libm), then ``extra_flags`` (e.g. ``-fsanitize=
    address,undefined -g``); ``cc``: default :func:`c_compiler`. Returns ``out``.

    Raises
    ------
    NativeLibraryError
        With the compiler's messages when it fails.
    """
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    cmd = [cc or c_compiler(), *flags, "-fPIC", "-shared",
           f'-D{DIGEST_MACRO}="{source_digest(sources)}"', *extra_flags, "-o", str(out),
           *map(str, sources), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise NativeLibraryError(f"compiling {', '.join(Path(s).name for s in sources)} "
                                 f"failed ({cmd[0]}):\n{proc.stderr.strip()[-3000:]}")
    return out
