"""Build step of quadcosim beyond pyproject.toml: the control laws in C (controller/c/).

Every ``controller/c/*.c`` is compiled into one plain shared library inside the package,
``controller/c/_qclaws<EXT_SUFFIX>``, which :mod:`controller.c.binding` loads with ctypes (it has
no Python API; the name only makes pip put it next to the binding, and ``pip install -e .``
builds it in place). It ships compiled in the wheel and is never compiled on first use.

Floating point: ``-ffp-contract=off`` (no fused multiply-add: the laws must give the same bits
as the Python cores and on every platform); no ``-ffast-math``. MSVC: ``/fp:precise``, which
does not contract either.
"""

from __future__ import annotations

from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

HERE = Path(__file__).resolve().parent
C_DIR = Path("controller") / "c"
#: the functions the library exports (qc_laws.h and the laws' headers)
EXPORTS = ["qc_api_version", "qc_layout", "qc_law_run", "qc_hypot",
           "qc_standpd_law", "qc_standpd_state_fields",
           "qc_raibert_law", "qc_raibert_reset_phase", "qc_raibert_state_fields",
           "qc_hopper_law", "qc_hopper_kinematics", "qc_hopper_state_fields"]
GCC_FLAGS = ["-std=c99", "-O2", "-ffp-contract=off", "-fno-fast-math", "-Wall", "-Wextra",
             "-pedantic", "-Wconversion"]
MSVC_FLAGS = ["/O2", "/fp:precise", "/W4"]


class BuildPlainLibrary(build_ext):
    """build_ext for a shared library without a Python module init function: the export list
    is the laws' C functions, not ``PyInit_<name>``, and the floating-point flags are fixed."""

    def get_export_symbols(self, ext: Extension) -> list[str]:
        return list(ext.export_symbols)

    def build_extension(self, ext: Extension) -> None:
        msvc = self.compiler.compiler_type == "msvc"
        ext.extra_compile_args = MSVC_FLAGS if msvc else GCC_FLAGS
        if not msvc:
            ext.libraries = ["m"]
        super().build_extension(ext)


setup(
    ext_modules=[
        Extension(
            "controller.c._qclaws",
            sources=sorted(str(p.relative_to(HERE)) for p in (HERE / C_DIR).glob("*.c")),
            depends=sorted(str(p.relative_to(HERE)) for p in (HERE / C_DIR).glob("*.h")),
            include_dirs=[str(C_DIR)],
            export_symbols=EXPORTS,
        )
    ],
    cmdclass={"build_ext": BuildPlainLibrary},
)
