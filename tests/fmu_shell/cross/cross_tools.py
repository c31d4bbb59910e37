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

import numpy as np
import pytest
from quadcosim.cosim.export.toolchains import ALL_TARGETS, Target, target
from quadcosim.cosim.paths import ROOT

#: the portable hosts' sources
HOSTS = ROOT / "tests" / "fmus" / "hosts"
#: FMI 2.0 and 3.0 headers
FMI_HEADERS = ROOT / "fmu_shell" / "include"  # the project's own FMI declarations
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


# ------------------------------------------------------------------ scripts of the C laws

#: host type of an FMI type (fmpy's ModelVariable.type)
_HOST_TYPES = {"2.0": {"Real": "R", "Integer": "I", "Boolean": "B", "String": "S",
                       "Enumeration": "I"},
               "3.0": {"Float64": "F64", "Int64": "I64", "Int32": "I32", "Boolean": "B",
                       "String": "S"}}


def _value(kind: str, v: object) -> str:
    if kind in ("R", "F64"):
        return f64(float(v))  # type: ignore[arg-type]
    if kind == "B":
        return str(int(bool(v)))
    if kind == "S":
        return text(str(v))
    return str(int(v))  # type: ignore[call-overload]


def law_script(version: str, md, case: dict, outputs: Sequence[str]) -> str:
    """The host script of a contract unit (a C-law FMU): ``case`` has ``t0``, ``h``,
    ``steps``, ``start`` (parameter name -> value), the input arrays ``q``, ``dq``,
    ``contact`` and ``commands`` (rows: steps, the last may be beyond) and the command names
    ``command_names``; ``outputs``: FMI 3.0 variable names (FMI 2.0: their elements, ``T`` ->
    ``T[1]``...). Inputs at t0 are also set in initialization mode (as fmpy does)."""
    var = {v.name: v for v in md.modelVariables}
    kinds = _HOST_TYPES[version]

    def scalars(name: str, n: int | None) -> list[str]:
        return [name] if n is None else [f"{name}[{i + 1}]" for i in range(n)]

    def group(name: str, n: int | None) -> tuple[str, list[str]]:
        """(host type, variable tokens) of a block of ``n`` elements (None: a scalar)."""
        if version == "2.0":
            names = scalars(name, n)
            return kinds[var[names[0]].type], [str(var[s].valueReference) for s in names]
        v = var[name]
        return kinds[v.type], [f"{v.valueReference}" + ("" if n is None else f":{n}")]

    n_steps = case["steps"]
    blocks = [("q", case["q"]), ("dq", case["dq"]), ("contact", case["contact"])]
    blocks += [(c, case["commands"][:, [k]]) for k, c in enumerate(case["command_names"])]
    inputs = [(name, group(name, None if name in case["command_names"] else a.shape[1]), a)
              for name, a in blocks]
    lines = [f"model {md.coSimulation.modelIdentifier}",
             f"{'guid' if version == '2.0' else 'token'} {md.guid}", "instance law",
             f"start {f64(case['t0'])}", f"step {f64(case['h'])}",
             f"stop {f64(case['t0'] + n_steps * case['h'])}"]
    for name, value in case["start"].items():
        kind = kinds[var[name].type]
        lines.append(f"param {kind} {var[name].valueReference} {_value(kind, value)}")

    def row(k: int) -> list[str]:
        return [_value(kind, x) for _name, (kind, _v), a in inputs for x in a[k]]

    first = iter(row(0))
    for _name, (kind, tokens), a in inputs:
        per = a.shape[1] // len(tokens)
        for tok in tokens:
            vr = tok.split(":")[0]
            lines.append(f"init {kind} {vr} " + " ".join(next(first) for _ in range(per)))
    lines += [f"input {kind} " + " ".join(tokens) for _n, (kind, tokens), _a in inputs]
    for name in outputs:
        dims = None
        if version == "2.0" and name not in var:
            dims = sum(1 for v in var if v.startswith(name + "["))
        elif version == "3.0" and var[name].dimensions:
            dims = int(var[name].dimensions[0].start)
        kind, tokens = group(name, dims)
        lines.append(f"output {kind} " + " ".join(tokens))
    lines += ["row " + " ".join(row(k)) for k in range(n_steps)]
    return "\n".join(lines) + "\n"


def output_values(path: Path) -> np.ndarray:
    """A host's output as numbers (rows: communication points; the time column dropped):
    ``x`` tokens as doubles, integers as floats."""
    _, rows = read_output(path)
    return np.array([[decode_f64(x) if x.startswith("x") else float(int(x)) for x in r[1:]]
                     for r in rows])
