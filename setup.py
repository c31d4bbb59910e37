"""Build step of quadcosim beyond pyproject.toml: the control laws in C (controller/c/), the
plants' kernels in C (plant/c/) and the master's plain C libraries (cosim/native.py: the
exchange engine cosim/master/engine.c, the results.csv formatter cosim/results/csv_text.c), at
the end of this file.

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

from setuptools import Extension, find_packages, setup
from setuptools.command.build_ext import build_ext
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent
C_DIR = Path("controller") / "c"
#: the functions the library exports (qc_laws.h and the laws' headers)
EXPORTS = ["qc_api_version", "qc_layout", "qc_law_run", "qc_hypot",
           "qc_standpd_law", "qc_standpd_state_fields",
           "qc_raibert_law", "qc_raibert_reset_phase", "qc_raibert_state_fields",
           "qc_hopper_law", "qc_hopper_kinematics", "qc_hopper_state_fields"]
GCC_FLAGS = ["-std=c99", "-O2", "-ffp-contract=off", "-fno-fast-math", "-Wall", "-Wextra",
             "-pedantic", "-Wconversion"]  # cosim/native.py GCC_FLAGS: the same (a test)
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


# ------------------------------------------------------------------------------------------
# The plants' kernels (plant/c/): a normal CPython extension module, plant.c._kernels, with
# its own flags; BuildPlainLibrary above stays as it is for the control laws' library.
PLANT_C_DIR = Path("plant") / "c"
PLANT_GCC_FLAGS = ["-std=c99", "-O2", "-ffp-contract=off", "-fno-fast-math", "-Wall", "-Wextra",
                   "-Werror", "-pedantic", "-fvisibility=hidden"]


def _plant_source_digest() -> str:
    """plant/c/source_digest.py by path: the package cannot be imported before it is built."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("_plant_c_source_digest",
                                                  HERE / PLANT_C_DIR / "source_digest.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.source_digest(HERE / PLANT_C_DIR)


class PlantKernels(Extension):
    """plant.c._kernels: every plant/c/*.c, libm, the flags above (MSVC: /fp:precise)."""

    def __init__(self) -> None:
        super().__init__(
            "quadcosim.plant.c._kernels",
            sources=sorted(str(p.relative_to(HERE)) for p in (HERE / PLANT_C_DIR).glob("*.c")),
            depends=sorted(str(p.relative_to(HERE)) for p in (HERE / PLANT_C_DIR).glob("*.h")),
            include_dirs=[str(PLANT_C_DIR)],
            define_macros=[("PK_SOURCE_DIGEST", f'"{_plant_source_digest()}"')],
        )


class BuildExtensions(BuildPlainLibrary):
    """build_ext for both: PlantKernels as a normal extension module, everything else by
    BuildPlainLibrary."""

    def get_export_symbols(self, ext: Extension) -> list[str]:
        if isinstance(ext, PlantKernels):
            return build_ext.get_export_symbols(self, ext)
        return super().get_export_symbols(ext)

    def build_extension(self, ext: Extension) -> None:
        if not isinstance(ext, PlantKernels):
            return super().build_extension(ext)
        msvc = self.compiler.compiler_type == "msvc"
        ext.extra_compile_args = MSVC_FLAGS if msvc else PLANT_GCC_FLAGS
        if not msvc:
            ext.libraries = ["m"]
        return build_ext.build_extension(self, ext)


# ------------------------------------------------------------------------------------------
# The master's plain C libraries (cosim/native.py, read by path: the package is not built yet):
# each one a shared library beside its sources, loaded by ctypes, built by BuildPlainLibrary
# with native.GCC_FLAGS and QC_SOURCE_DIGEST, the digest of its sources.
def _native():
    import importlib.util

    spec = importlib.util.spec_from_file_location("_quadcosim_native", HERE / "cosim" / "native.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


NATIVE = _native()
#: module name -> (its sources relative to this file, the functions it exports)
PLAIN_LIBRARIES = {
    "quadcosim.cosim.master._qcengine": (["cosim/master/engine.c"],
                                         ["qc_run", "qc_steps", "qc_engine_interface",
                                          "qc_engine_source_digest"]),
    "quadcosim.cosim.results._qccsvtext": (["cosim/results/csv_text.c"],
                                           ["qc_csv_text", "qc_csv_text_version",
                                            "qc_csv_text_source_digest"]),
}


def plain_library(name: str, sources: list[str], exports: list[str]) -> Extension:
    digest = NATIVE.source_digest([HERE / s for s in sources])
    return Extension(name, sources=sources, define_macros=[(NATIVE.DIGEST_MACRO, f'"{digest}"')],
                     export_symbols=exports)


# ------------------------------------------------------------------------------------------
# One top-level package, quadcosim: the checkout's folders are its subpackages (quadcosim/ holds
# only the package's own __init__), and every data file the project reads at run time ships
# inside it (C sources the builders compile, parameters, systems, scenarios, sweeps, terrain).
TOP_FOLDERS = ("plant", "controller", "cosim", "params", "fmu_shell")
PACKAGE_DIR = {"quadcosim": "quadcosim", **{f"quadcosim.{f}": f for f in TOP_FOLDERS}}
PACKAGES = ["quadcosim"] + [f"quadcosim.{f}" + (f".{p}" if p else "")
                            for f in TOP_FOLDERS for p in ["", *find_packages(f)]]
PACKAGE_DATA = {
    "quadcosim.params": ["*.toml", "scenarios/*.toml", "systems/*.toml", "sweeps/*.toml",
                         "terrain/*.toml", "terrain/*.csv"],
    "quadcosim.controller.c": ["*.h", "*.c", "*.md"],
    "quadcosim.plant.c": ["*.h", "*.c"],
    "quadcosim.cosim.master": ["*.c"],
    "quadcosim.cosim.results": ["*.c"],
    "quadcosim.cosim.export": ["*.txt"],  # runtime_manifest.txt
    "quadcosim.fmu_shell": ["binary/*.c", "binary/*.h", "cunit/*.c", "cunit/*.h", "include/*.h"],
}



#: files of the repository outside the package folders that the code reads at build time, as
#: ``paths.PACKAGE_ROOT / NAME`` (the licence, and the contract's tables that each Python FMU's
#: documentation/ is written from): copied to the same place under quadcosim/
CHECKOUT_FILES = ("LICENSE", "docs/contract.md")


class BuildPy(build_py):
    """build_py that also puts :data:`CHECKOUT_FILES` into the package (quadcosim/LICENSE,
    quadcosim/docs/contract.md), where the code finds them as in a checkout (``pip install
    -e .``: the repository's own files)."""

    def run(self) -> None:
        super().run()
        if not getattr(self, "editable_mode", False):
            for name in CHECKOUT_FILES:
                dest = Path(self.build_lib) / "quadcosim" / name
                self.mkpath(str(dest.parent))
                self.copy_file(str(HERE / name), str(dest))


setup(
    packages=PACKAGES,
    package_dir=PACKAGE_DIR,
    package_data=PACKAGE_DATA,
    ext_modules=[
        Extension(
            "quadcosim.controller.c._qclaws",
            sources=sorted(str(p.relative_to(HERE)) for p in (HERE / C_DIR).glob("*.c")),
            depends=sorted(str(p.relative_to(HERE)) for p in (HERE / C_DIR).glob("*.h")),
            include_dirs=[str(C_DIR)],
            export_symbols=EXPORTS,
        ),
        PlantKernels(),
        *(plain_library(name, *entry) for name, entry in PLAIN_LIBRARIES.items()),
    ],
    cmdclass={"build_ext": BuildExtensions, "build_py": BuildPy},
)
