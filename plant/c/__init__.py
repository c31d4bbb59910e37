"""The plants' kernels in C, compiled at build time into the extension module ``_kernels``.

``plant/c/*.c`` (C99, libm only: ``terrain.c``, ``quadruped_contact.c``, ``leg2d_contact.c``,
``pk_common.c``, and ``_kernels.c``, the CPython module) are compiled by ``setup.py``
(``pip install -e .``, or ``python setup.py build_ext --inplace``) into
``plant/c/_kernels<EXT_SUFFIX>``, which the plant FMUs ship beside these sources. Nothing is
compiled at run time. :data:`kernels` is that module; the plants use it through
:mod:`plant.quadruped.contact` and :mod:`plant.leg2d.contact`.

Importing this package refuses a module that is missing or was built from other sources than
the ones beside it (``SOURCE_DIGEST``, :mod:`plant.c.source_digest`).

Imports: the standard library (it loads the compiled extension); the C includes only libm.
"""

from __future__ import annotations

from pathlib import Path

from quadcosim.plant.c.source_digest import source_digest

HERE = Path(__file__).resolve().parent
_REBUILD = "rebuild it: `pip install -e .` or `python setup.py build_ext --inplace` in the " \
           "repository"

try:
    from quadcosim.plant.c import _kernels as kernels
except ImportError as exc:  # not built (or built for another interpreter)
    raise ImportError(f"the plants' C kernels plant.c._kernels are not built in {HERE} "
                      f"({exc}); {_REBUILD}") from exc

_digest = source_digest(HERE)
if _digest is not None and _digest != kernels.SOURCE_DIGEST:
    raise ImportError(f"plant.c._kernels ({kernels.__file__}) was built from other sources "
                      f"than {HERE}/*.c, *.h (digest {kernels.SOURCE_DIGEST[:12] or 'none'}, "
                      f"the sources' {_digest[:12]}); {_REBUILD}")

__all__ = ["kernels"]
