"""The C toolchains that build FMU binaries (and test hosts) for each platform we ship.

Three targets, each a :class:`Target` (name = its FMI 3.0 platform tuple):

* ``x86_64-linux`` (FMI 2.0 folder ``linux64``): the native ``gcc`` (Debian ``gcc``);
* ``aarch64-linux`` (no FMI 2.0 folder): ``aarch64-linux-gnu-gcc`` (Debian
  ``gcc-aarch64-linux-gnu`` and ``libc6-dev-arm64-cross``), run here under
  ``qemu-aarch64 -L /usr/aarch64-linux-gnu`` (Debian ``qemu-user``);
* ``x86_64-windows`` (FMI 2.0 folder ``win64``): ``x86_64-w64-mingw32-gcc`` (Debian
  ``gcc-mingw-w64-x86-64``), libraries ``.dll``, programs ``.exe``, run here under ``wine``
  (Debian ``wine`` and ``wine64``).

FMI 2.0 names no ARM folder, so ``aarch64-linux`` is a target of FMI 3.0 FMUs only.

Every compile uses ``-std=c99 -O2 -ffp-contract=off`` (no fused multiply-add: aarch64's GCC
contracts ``a*b + c`` by default, which would change results against x86-64). Shared
libraries export only the FMI functions:

* on Linux with ``-fvisibility=hidden``: the standard headers' ``FMI2_Export`` /
  ``FMI3_Export`` expand to ``visibility("default")`` under GCC;
* on Windows the same macros expand to ``__declspec(dllexport)`` (``_WIN32`` is defined by
  MinGW), and ``-Wl,--exclude-all-symbols`` keeps the linker from exporting anything else;
  ``-static-libgcc`` leaves KERNEL32 and msvcrt as the only imports.

``exports=`` names the exported functions explicitly instead (a linker version script on Linux,
where ``-fvisibility=hidden`` is then left out, a ``.def`` file on Windows) for sources that do
not use the export macros.

:func:`unit_targets` gives the same targets in the form ``cosim.export.c_unit`` takes
(``build_c_unit_fmu(..., targets=unit_targets(version)[0])``), the native one first.

When a compiler is missing, :func:`targets` leaves its target out and :func:`skipped` says which
Debian package brings it; :func:`build_binaries` builds what it can and reports the rest::

    report = build_binaries("3.0", sources, include_dirs, {"QC_X": "1"}, fmu_dir, "StandPD")
    report.built    # {"x86_64-linux": Path(.../binaries/x86_64-linux/StandPD.so), ...}
    report.skipped  # ["aarch64-linux: no aarch64-linux-gnu-gcc (apt-get install ...)"]

:meth:`Target.runner` is how this machine runs the target's programs: directly, under
``qemu-aarch64 -L /usr/aarch64-linux-gnu`` (binfmt is not assumed) or under ``wine``.
"""

from __future__ import annotations

import platform as _platform
import shutil
import subprocess
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["ALL_TARGETS", "BuildReport", "CompileError", "Target", "build_binaries",
           "skipped", "target", "targets", "unit_targets"]

#: flags of every compile, every target
BASE_FLAGS = ("-std=c99", "-O2", "-ffp-contract=off")
#: the FMI versions we build
FMI_VERSIONS = ("2.0", "3.0")


class CompileError(RuntimeError):
    """A compiler is missing or a compile failed (the message has the command and its stderr)."""


@dataclass(frozen=True)
class Target:
    """One platform: its compiler, its FMU binary folders and how to run its programs here."""

    #: the FMI 3.0 platform tuple, also our name of the target
    name: str
    #: the FMI 2.0 binaries folder, or None (FMI 2.0 has no name for this platform)
    fmi2_folder: str | None
    #: compiler commands, first found on PATH wins
    compilers: tuple[str, ...]
    #: the Debian packages that bring the compiler and its C library
    packages: tuple[str, ...]
    #: file name suffix of a shared library and of a program
    shared_suffix: str
    exe_suffix: str
    #: flags of a shared library, of a program (before the sources), libraries (after them)
    shared_flags: tuple[str, ...]
    program_flags: tuple[str, ...]
    libs: tuple[str, ...] = ("-lm",)
    #: the command prefix that runs this target's programs on another machine kind, with the
    #: Debian package that brings it; empty when the program runs natively
    emulator: tuple[str, ...] = ()
    emulator_package: str = ""
    #: machine (platform.machine()) and system on which the programs run natively
    native_machine: str = ""
    native_system: str = "Linux"
    windows: bool = field(default=False)

    # ---------------------------------------------------------------- what is here

    def folder(self, fmi_version: str) -> str:
        """The ``binaries/`` folder of this target in an FMU of ``fmi_version``."""
        if fmi_version == "3.0":
            return self.name
        if fmi_version == "2.0" and self.fmi2_folder:
            return self.fmi2_folder
        raise ValueError(f"FMI {fmi_version} has no binaries folder for {self.name}")

    def supports(self, fmi_version: str) -> bool:
        """Whether an FMU of ``fmi_version`` can carry a binary of this target."""
        return fmi_version == "3.0" or (fmi_version == "2.0" and self.fmi2_folder is not None)

    def compiler(self) -> str | None:
        """The compiler's full path, or None if none of :attr:`compilers` is on PATH."""
        for name in self.compilers:
            found = shutil.which(name)
            if found:
                return found
        return None

    def available(self) -> bool:
        """Whether this machine can compile for the target."""
        return self.compiler() is not None

    def missing(self) -> str:
        """Why the target cannot be built here ("" when it can)."""
        if self.available():
            return ""
        return (f"{self.name}: no {' or '.join(self.compilers)} "
                f"(apt-get install {' '.join(self.packages)})")

    def is_native(self) -> bool:
        """Whether this machine runs the target's programs without an emulator."""
        machine = _platform.machine().lower()
        return (_platform.system() == self.native_system
                and machine in (self.native_machine, _alias(self.native_machine)))

    def runner(self) -> list[str] | None:
        """The command prefix that runs this target's programs here ([] natively), or None
        when the emulator is not installed (see :meth:`runner_missing`). Wine also wants
        ``WINEPREFIX`` (a folder owned by the user) and ``WINEDEBUG=-all`` in the environment.
        """
        if self.is_native():
            return []
        if not self.emulator or shutil.which(self.emulator[0]) is None:
            return None
        return list(self.emulator)

    def runner_missing(self) -> str:
        """Why the target's programs cannot run here ("" when they can)."""
        if self.runner() is not None:
            return ""
        if not self.emulator:
            return f"{self.name}: its programs do not run on this machine"
        return f"{self.name}: no {self.emulator[0]} (apt-get install {self.emulator_package})"

    # ---------------------------------------------------------------- compiling

    def flags(self, kind: str = "shared") -> list[str]:
        """All flags before the sources for ``kind`` ("shared" or "program")."""
        if kind not in ("shared", "program"):
            raise ValueError(f"kind is 'shared' or 'program', not {kind!r}")
        return [*BASE_FLAGS, *(self.shared_flags if kind == "shared" else self.program_flags)]

    def compile(self, sources: Sequence[str | Path], include_dirs: Sequence[str | Path],
                defines: Mapping[str, str | None] | Sequence[str], out_path: str | Path, *,
                kind: str = "shared", extra_flags: Sequence[str] = (),
                exports: Sequence[str] | None = None, libs: Sequence[str] = ()) -> Path:
        """Compile and link ``sources`` into ``out_path`` (a shared library or a program).

        ``defines``: ``{"NAME": "value"}`` (``None``: just ``-DNAME``) or ready ``NAME=value``
        strings; values are passed as they are (quote C strings yourself: ``'"text"'``).
        ``exports``: the only symbols a shared library exports (else the FMI export macros
        decide). ``extra_flags`` go after the target's flags, ``libs`` before its own
        libraries. Raises :class:`CompileError` with the command and the compiler's stderr.
        """
        cc = self.compiler()
        if cc is None:
            raise CompileError(self.missing())
        out = Path(out_path)
        out.parent.mkdir(parents=True, exist_ok=True)
        flags = self.flags(kind)
        if exports is not None:  # the version script decides, not the symbols' visibility
            flags = [f for f in flags if f != "-fvisibility=hidden"]
        cmd = [cc, *flags, *extra_flags]
        cmd += [f"-I{Path(d)}" for d in include_dirs]
        cmd += _define_flags(defines)
        with tempfile.TemporaryDirectory(prefix="qc-toolchain-") as tmp:
            if exports is not None:
                if kind != "shared":
                    raise ValueError("exports= applies to shared libraries only")
                cmd += self._export_flags(list(exports), Path(tmp))
            cmd += ["-o", str(out), *(str(s) for s in sources), *libs, *self.libs]
            proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise CompileError(f"{self.name}: compiling {out.name} failed:\n{' '.join(cmd)}\n"
                               f"{proc.stderr.strip()}")
        return out

    def link_flags(self) -> tuple[str, ...]:
        """The flags of a shared library beyond ``-shared``, ``-fPIC`` and visibility: what
        a builder with its own shared-library flags (``cosim.export.c_unit``) adds."""
        return tuple(f for f in self.shared_flags
                     if f not in ("-shared", "-fPIC", "-fvisibility=hidden"))

    def _export_flags(self, names: list[str], tmp: Path) -> list[str]:
        if self.windows:
            deffile = tmp / "exports.def"
            deffile.write_text("EXPORTS\n" + "".join(f"    {n}\n" for n in names))
            return [str(deffile)]
        script = tmp / "exports.map"
        script.write_text("{\n  global:\n" + "".join(f"    {n};\n" for n in names)
                          + "  local: *;\n};\n")
        return [f"-Wl,--version-script={script}"]


def _alias(machine: str) -> str:
    return {"x86_64": "amd64", "aarch64": "arm64"}.get(machine, machine)


def _define_flags(defines: Mapping[str, str | None] | Sequence[str]) -> list[str]:
    if isinstance(defines, Mapping):
        return [f"-D{k}" if v is None else f"-D{k}={v}" for k, v in defines.items()]
    return [d if d.startswith("-D") else f"-D{d}" for d in defines]


_LINUX_SHARED = ("-shared", "-fPIC", "-fvisibility=hidden", "-Wl,--no-undefined",
                 "-Wl,--as-needed")
_LINUX_PROGRAM = ("-Wl,--as-needed",)

X86_64_LINUX = Target(
    name="x86_64-linux", fmi2_folder="linux64",
    # the triplet-named gcc first: on another machine kind a plain gcc would build for that one
    compilers=("x86_64-linux-gnu-gcc",) + (("gcc", "cc") if _platform.machine() == "x86_64"
                                           and _platform.system() == "Linux" else ()),
    packages=("gcc",) if _platform.machine() == "x86_64" else ("gcc-x86-64-linux-gnu",),
    shared_suffix=".so", exe_suffix="", shared_flags=_LINUX_SHARED, program_flags=_LINUX_PROGRAM,
    emulator=("qemu-x86_64", "-L", "/usr/x86_64-linux-gnu"), emulator_package="qemu-user",
    native_machine="x86_64")

AARCH64_LINUX = Target(
    name="aarch64-linux", fmi2_folder=None,
    compilers=("aarch64-linux-gnu-gcc",),
    packages=("gcc-aarch64-linux-gnu", "libc6-dev-arm64-cross"),
    shared_suffix=".so", exe_suffix="", shared_flags=_LINUX_SHARED, program_flags=_LINUX_PROGRAM,
    emulator=("qemu-aarch64", "-L", "/usr/aarch64-linux-gnu"), emulator_package="qemu-user",
    native_machine="aarch64")

X86_64_WINDOWS = Target(
    name="x86_64-windows", fmi2_folder="win64",
    compilers=("x86_64-w64-mingw32-gcc",),
    packages=("gcc-mingw-w64-x86-64",),
    shared_suffix=".dll", exe_suffix=".exe",
    shared_flags=("-shared", "-static-libgcc", "-Wl,--exclude-all-symbols"),
    program_flags=("-static-libgcc",),
    emulator=("wine",), emulator_package="wine wine64",
    native_machine="amd64", native_system="Windows", windows=True)

#: every target we know, the native one first
ALL_TARGETS: tuple[Target, ...] = (X86_64_LINUX, AARCH64_LINUX, X86_64_WINDOWS)


def target(name: str) -> Target:
    """The target named by its FMI 3.0 tuple or its FMI 2.0 folder (``win64``, ``linux64``)."""
    for t in ALL_TARGETS:
        if name in (t.name, t.fmi2_folder):
            return t
    raise ValueError(f"unknown target {name!r}; one of {[t.name for t in ALL_TARGETS]}")


def targets(fmi_version: str, *, only_available: bool = True) -> list[Target]:
    """The targets an FMU of ``fmi_version`` can carry, by default only those whose compiler
    is on this machine (the others: :func:`skipped`)."""
    if fmi_version not in FMI_VERSIONS:
        raise ValueError(f"FMI version is one of {FMI_VERSIONS}, not {fmi_version!r}")
    return [t for t in ALL_TARGETS
            if t.supports(fmi_version) and (t.available() or not only_available)]


def skipped(fmi_version: str) -> list[str]:
    """One line per target of ``fmi_version`` that cannot be built here: what is missing and
    which Debian packages bring it."""
    return [t.missing() for t in targets(fmi_version, only_available=False)
            if not t.available()]


def unit_targets(fmi_version: str) -> tuple[list, list[str]]:
    """The :class:`cosim.export.c_unit.Target` of every target of ``fmi_version`` this machine
    can build (for ``build_c_unit_fmu(..., targets=...)``), and :func:`skipped`'s lines.

    ``c_unit.compile_binary`` adds its own ``-std=c99 -O2 -ffp-contract=off`` and the
    shared-library flags; each target adds what it needs beyond them (:meth:`Target.link_flags`).
    """
    from quadcosim.cosim.export import c_unit  # the C-law builder; imported only when asked for

    made = [c_unit.Target(t.compiler() or "", t.folder(fmi_version), t.link_flags())
            for t in targets(fmi_version)]
    return made, skipped(fmi_version)


@dataclass
class BuildReport:
    """What :func:`build_binaries` made: ``built`` (binaries folder -> library) and
    ``skipped`` (one line per target it could not build, with the Debian packages)."""

    built: dict[str, Path] = field(default_factory=dict)
    skipped: list[str] = field(default_factory=list)


def build_binaries(fmi_version: str, sources: Sequence[str | Path],
                   include_dirs: Sequence[str | Path],
                   defines: Mapping[str, str | None] | Sequence[str], fmu_dir: str | Path,
                   model_identifier: str, *, extra_flags: Sequence[str] = (),
                   exports: Sequence[str] | None = None,
                   only: Sequence[str] | None = None) -> BuildReport:
    """Build ``fmu_dir/binaries/<folder>/<model_identifier><suffix>`` for every target of
    ``fmi_version`` this machine has a compiler for (``only``: those target names).

    A missing compiler is reported in ``skipped``; a failing compile raises
    :class:`CompileError`.
    """
    report = BuildReport()
    for t in targets(fmi_version, only_available=False):
        if only is not None and t.name not in only and t.fmi2_folder not in only:
            continue
        if not t.available():
            report.skipped.append(t.missing())
            continue
        folder = t.folder(fmi_version)
        out = Path(fmu_dir) / "binaries" / folder / f"{model_identifier}{t.shared_suffix}"
        report.built[folder] = t.compile(sources, include_dirs, defines, out,
                                         extra_flags=extra_flags, exports=exports)
    return report
