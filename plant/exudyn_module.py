"""Which of Exudyn's two compiled modules the plants run on, chosen in one place.

Exudyn ships ``exudynCPP`` (range-checked, baseline instruction set) and ``exudynCPPfast``
(no range checks, AVX2). They integrate the same equations with the same algorithms; the fast
one takes about 35 % less time per RK4 step of the quadruped's tree (``quadcosim bench``
prints the module it used). Results of the two agree to round-off, not bit for bit (AVX2 sums
in another order); a run is bit-identical run after run with either.

The choice is made when Exudyn is first imported in a process, by the environment variable
:data:`ENV` = ``fast`` (the default; Exudyn falls back to the regular module on a CPU without
AVX2) or ``regular``. If Exudyn is already imported (a host imported it first), that module is
used as it is. Exudyn's own "Imported exudyn fast version" banner is kept off stdout so that
``--json`` output stays parseable.

Every plant module gets Exudyn through :func:`exudyn`, never by ``import exudyn`` at the top.
"""

from __future__ import annotations

import contextlib
import io
import os
import sys
import threading
from types import ModuleType

#: environment variable that picks the module: "fast" (default) or "regular"
ENV = "QUADCOSIM_EXUDYN"
CHOICES = ("fast", "regular")
#: held while Exudyn is first imported: two threads (two plant instances initialized at once in
#: one host) must not both set ``sys.exudynFast`` and swap ``sys.stdout``, nor may one take the
#: half-initialized module the other's import has already put into ``sys.modules``
_IMPORT_LOCK = threading.Lock()
#: the module once imported through :func:`exudyn`
_module: ModuleType | None = None


def exudyn() -> ModuleType:
    """The ``exudyn`` package, imported with the module :data:`ENV` asks for.

    Raises
    ------
    ValueError
        If :data:`ENV` holds anything but ``fast`` or ``regular``.
    """
    global _module
    if _module is not None:
        return _module
    with _IMPORT_LOCK:
        if _module is None:
            _module = _import()
    return _module


def _import() -> ModuleType:
    """Import Exudyn (under :data:`_IMPORT_LOCK`); a module a host imported is taken as it is
    (``import`` waits until its import is complete)."""
    if "exudyn" in sys.modules:
        import exudyn as module

        return module
    choice = os.environ.get(ENV, "fast").strip().lower() or "fast"
    if choice not in CHOICES:
        raise ValueError(f"environment variable {ENV}={os.environ[ENV]!r}: expected one of "
                         f"{', '.join(CHOICES)}")
    had = hasattr(sys, "exudynFast")
    previous = getattr(sys, "exudynFast", None)
    sys.exudynFast = choice == "fast"
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            import exudyn as module
    finally:
        if had:
            sys.exudynFast = previous
        else:
            del sys.exudynFast
    return module


def compiled_module_name() -> str:
    """``exudynCPPfast`` or ``exudynCPP``: the compiled module in use (imports Exudyn)."""
    return str(getattr(exudyn(), "_compiledModuleName", "exudynCPP"))
