"""Helpers of the cross-platform FMU tests (``tests/fmu_shell/cross/``).

* :func:`need`: skip a test whose tool is missing, or fail it when ``CI=true`` (``.ci/run``
  installs every cross compiler and emulator, so there a missing tool is a broken CI);
* :func:`build_host`: the portable FMI hosts of ``tests/fmus/hosts/`` for one target, built
  with :mod:`cosim.export.toolchains`;
* :class:`Runner`: runs a target's program here, natively, under ``qemu-aarch64 -L
  /usr/aarch64-linux-gnu`` or under ``wine`` (its own prefix, ``WINEDEBUG=-all``), and turns
  this machine's paths into the ones the program sees (``Z:\\...`` under wine);
* the host script's value forms (:func:`f64`, :func:`f32`, :func:`text`) and a reader of the
  hosts' output (:func:`read_output`, :func:`decode_f64`).
"""

from __future__ import annotations

import os
import shutil
import struct
import subprocess
import tempfile
from collections.abc import Iterable, Sequence
from pathlib import Path

import fmpy
import pytest

from cosim.export.toolchains import ALL_TARGETS, Target, target
from cosim.paths import ROOT

#: the portable hosts' sources
HOSTS = ROOT / "tests" / "fmus" / "hosts"
#: FMI 2.0 and 3.0 headers (shipped with FMPy)
FMI_HEADERS = Path(fmpy.__file__).parent / "c-code"
#: the target names, the native one first
NATIVE = "x86_64-linux"
CROSS = [t.name for t in ALL_TARGETS if t.name != NATIVE]
#: a run of one host program must end within this (s)
RUN_TIMEOUT = 120.0


def in_ci() -> bool:
    """Whether this is a CI run (``CI=true``): a missing tool fails instead of skipping."""
    return os.environ.get("CI", "").lower() == "true"


def need(ok: bool, reason: str) -> None:
    """Skip the test unless ``ok``; in CI fail it instead (``.ci/run`` installs every tool)."""
    if ok:
        return
    if in_ci():
        pytest.fail(f"CI=true but {reason}: .ci/run should have installed it", pytrace=False)
    pytest.skip(reason)


def need_target(name: str, run: bool = True) -> Target:
    """The target ``name``, after :func:`need` of its compiler (and, with ``run``, of its
    emulator)."""
    t = target(name)
    need(t.available(), t.missing())
    if run:
        need(t.runner() is not None, t.runner_missing())
    return t


def build_host(t: Target, fmi_version: str, dest: Path) -> Path:
    """``dest/fmi2_host`` or ``fmi3_host`` (``.exe`` on Windows) for target ``t``, strict
    warnings on."""
    name = "fmi2_host" if fmi_version == "2.0" else "fmi3_host"
    exe = dest / f"{name}{t.exe_suffix}"
    if exe.exists():
        return exe
    extra = ["-Wall", "-Wextra", "-Wpedantic", "-Werror"]
    extra += ["-municode"] if t.windows else []  # wmain: UTF-16 arguments
    libs = [] if t.windows else ["-ldl"]
    return t.compile([HOSTS / f"{name}.c", HOSTS / "host_common.c"], [HOSTS, FMI_HEADERS], {},
                     exe, kind="program", extra_flags=extra, libs=libs)


class Runner:
    """Runs programs of any target on this machine; one wine prefix for its lifetime."""

    def __init__(self) -> None:
        self._wine_prefix: Path | None = None

    def wine_env(self) -> dict[str, str]:
        """The environment of a wine run: a prefix of our own, made on first use."""
        if self._wine_prefix is None:
            self._wine_prefix = Path(tempfile.mkdtemp(prefix="qc-wine-"))
            env = self._env_with_prefix()
            # a persistent wineserver first: else every run starts one and its services
            # (~2.5 s a run). It stays 2 min after its last client (also when close() is never
            # reached). It detaches; its output must not hold our pipes open.
            subprocess.run(["wineserver", "-p120"], env=env, stdin=subprocess.DEVNULL,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=60,
                           check=True)
            # first use creates the prefix (~6 s); mono and gecko are not wanted. Its services
            # live on with the server: files, not pipes, take their output
            proc = _run(["wine", "wineboot", "--init"], env, 300)
            if proc.returncode != 0:
                raise RuntimeError(f"wineboot --init failed ({proc.returncode}): {proc.stderr}")
        return self._env_with_prefix()

    def _env_with_prefix(self) -> dict[str, str]:
        env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
        env.update(WINEPREFIX=str(self._wine_prefix), WINEDEBUG="-all",
                   WINEDLLOVERRIDES="mscoree,mshtml=")
        return env

    def close(self) -> None:
        """Stop this prefix's wineserver and remove the prefix."""
        if self._wine_prefix is None:
            return
        subprocess.run(["wineserver", "-k"], env=self._env_with_prefix(), capture_output=True,
                       timeout=60)
        subprocess.run(["wineserver", "-w"], env=self._env_with_prefix(), capture_output=True,
                       timeout=60)
        shutil.rmtree(self._wine_prefix, ignore_errors=True)
        self._wine_prefix = None

    @staticmethod
    def path(t: Target, p: str | Path) -> str:
        """``p`` as the target's program sees it (wine maps ``/`` to drive ``Z:``)."""
        p = str(Path(p).resolve())
        return "Z:" + p.replace("/", "\\") if t.windows else p

    def run(self, t: Target, exe: Path, args: Sequence[str | Path], *, paths: Iterable[int] = (),
            env: dict[str, str] | None = None,
            timeout: float = RUN_TIMEOUT) -> subprocess.CompletedProcess:
        """Run ``exe`` of target ``t`` with ``args``; the arguments at indices ``paths`` are
        translated by :meth:`path`. ``env`` adds variables (their values used as they are)."""
        prefix = t.runner()
        if prefix is None:
            raise RuntimeError(t.runner_missing())
        base = self.wine_env() if t.windows else dict(os.environ)
        base.update(env or {})
        index = set(paths)
        argv = [self.path(t, a) if i in index else str(a) for i, a in enumerate(args)]
        return _run([*prefix, str(exe), *argv], base, timeout)


def _run(cmd: list[str], env: dict[str, str], timeout: float) -> subprocess.CompletedProcess:
    """Run ``cmd`` with its output in files: a process it leaves behind (wine's services)
    cannot keep a pipe open and hang the wait."""
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        proc = subprocess.run(cmd, env=env, stdin=subprocess.DEVNULL, stdout=out, stderr=err,
                              timeout=timeout)
        out.seek(0)
        err.seek(0)
        return subprocess.CompletedProcess(cmd, proc.returncode,
                                           out.read().decode("utf-8", "replace"),
                                           err.read().decode("utf-8", "replace"))


# ------------------------------------------------------------------ script values and output


def f64(x: float) -> str:
    """A double as the hosts read it exactly: ``x`` and its 16 hex digits."""
    return "x" + struct.pack(">d", x).hex()


def f32(x: float) -> str:
    """A float (``x`` rounded to single precision) as ``x`` and its 8 hex digits."""
    return "x" + struct.pack(">f", x).hex()


def text(s: str) -> str:
    """A string token: percent-encoded bytes (``%`` alone: the empty string)."""
    if not s:
        return "%"
    out = []
    for b in s.encode():
        out.append(chr(b) if 32 < b < 127 and b != ord("%") else f"%{b:02X}")
    return "".join(out)


def decode_f64(token: str) -> float:
    """The double of an ``x`` + 16 hex digits token."""
    assert token[0] == "x" and len(token) == 17, token
    return struct.unpack(">d", bytes.fromhex(token[1:]))[0]


def read_output(path: Path) -> tuple[list[str], list[list[str]]]:
    """A host's output: the column names and the rows of tokens (a ``discard`` or
    ``terminate`` line is a row too)."""
    lines = path.read_text().splitlines()
    assert lines and lines[0].startswith("# t"), f"{path}: no header"
    return lines[0][2:].split(), [line.split() for line in lines[1:]]


def ulp_distance(a: float, b: float) -> int:
    """How many doubles lie between ``a`` and ``b`` (0: the same double; both finite)."""

    def ordered(x: float) -> int:
        (i,) = struct.unpack("<q", struct.pack("<d", x))
        return i if i >= 0 else -(1 << 63) - i

    return abs(ordered(a) - ordered(b))
