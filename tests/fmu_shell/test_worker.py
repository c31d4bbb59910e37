"""Our FMU binary's worker process (``fmu_shell/binary/worker.c``, ``worker_proxy.c``).

In a host whose Python is not the FMU's very build, the unit runs in ``MODEL_worker``, a
process of its own exchanging with MODEL.so through shared memory. ``QUADCOSIM_FMU_PROCESS``
forces either path, so these tests run it from the interpreter that built the FMUs:

* the trot of the plant with the C Raibert controller through the project's master, 1 s at
  1 ms: every exchanged value of every step equal bit for bit to the in-process run; the cost
  per step is measured (printed, not a gate);
* FMU states through the worker: saved, continued, restored, continued: the same bits; a
  serialized state is the same bytes as in process, and one made in process restores in the
  worker;
* every status a Python unit gives (QcStatusPy: OK to Fatal, Discard with terminated, an
  exception), its log lines with ``%`` signs, a non-ASCII string, a Real with a Python getter:
  the same through the worker as in process, line for line;
* the worker killed or stopped (a hang): the next call is fmi2Error with one log line naming
  it, the host goes on, the instance frees; freeing ends the worker; the host's death ends it;
* a plain C host under ``env -i`` forced to the worker, and the FMI 3.0 plant: the same bytes;
* unforced, this interpreter runs the unit in process, and in a worker once the FMU records
  another numpy or another Python build;
* a worker that cannot start the FMU's Python fails the instantiation with one line;
* a bad value of ``QUADCOSIM_FMU_PROCESS`` is refused naming the variable and the values.

The host of another Python (FMPy on the system's python3 and on pyenv's 3.12) is in
``test_foreign_host.py``.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from quadcosim.cosim.config.load import load_system
from quadcosim.cosim.export.builder import FMU_SPECS, build_fmu
from quadcosim.cosim.master.core import Master

H = 1e-3
TROT_TIME = 1.0


@pytest.fixture(scope="module")
def plant_dir(tmp_path_factory) -> Path:
    fmu = build_fmu(FMU_SPECS["plant"])
    d = tmp_path_factory.mktemp("plant")
    with zipfile.ZipFile(fmu) as z:
        z.extractall(d)
    return d


@pytest.fixture(scope="module")
def trot_fmus() -> None:
    build_fmu(FMU_SPECS["plant"])
    build_fmu(FMU_SPECS["raibert"])


def workers() -> list[int]:
    """Pids of the worker processes that are children of this one."""
    out = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmd = (entry / "cmdline").read_bytes()
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        if ppid == os.getpid() and b"--quadcosim-fmu-worker" in cmd:
            out.append(int(entry.name))
    return out


def in_fresh_process(call: str) -> dict:
    """``call`` (an expression of this module) evaluated in a fresh interpreter: a plant in
    process runs on the Exudyn module its host imported first (plant/exudyn_module.py), so a
    comparison with the worker starts from a host that imported none."""
    here = Path(__file__).resolve().parent
    code = (f"import json, sys; sys.path[:0] = [{str(here)!r}, {str(here.parent)!r}]; "
            f"import test_worker as t; print(json.dumps(t.{call}))")
    env = {k: v for k, v in os.environ.items()
           if k not in ("QUADCOSIM_FMU_PROCESS", "QUADCOSIM_EXUDYN")}
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=900, env=env)
    assert p.returncode == 0, p.stderr[-3000:]
    return json.loads(p.stdout.strip().splitlines()[-1])


def trot(mode: str) -> tuple[list[bytes], float, int]:
    """Every exchange buffer after every step of 1 s of the trot, the stepping loop's wall
    time and the number of steps, with the plant in process or in its worker."""
    os.environ["QUADCOSIM_FMU_PROCESS"] = mode
    rows: list[bytes] = []

    class Snap:
        def check(self, t: float) -> None:
            rows.append(b"".join(b.tobytes() for b in m._buffers()))

    with Master(load_system("trot"), stop_time=TROT_TIME, step=H) as m:
        m.check()
        m.initialize()
        if mode == "worker":
            assert len(workers()) == 1  # the plant's; the controller is a C unit
        outcome = m.run(monitors=[Snap()])
    assert outcome.status == "completed", outcome.error
    assert not workers()  # freeing the instance ended its worker
    return rows, outcome.wall_time, outcome.steps


def trot_pair() -> dict:
    """The trot in process, then through the worker (in one fresh host)."""
    inside, t_in, n = trot("inprocess")
    outside, t_out, n_out = trot("worker")
    return {"n": n, "n_out": n_out, "rows": len(inside), "rows_out": len(outside),
            "equal": inside == outside, "distinct": len(set(inside)), "t_in": t_in,
            "t_out": t_out}


def test_trot_through_the_worker_is_bit_identical(trot_fmus):
    r = in_fresh_process("trot_pair()")
    n = r["n"]
    assert n == r["n_out"] == round(TROT_TIME / H) == r["rows"] - 1 == r["rows_out"] - 1  # t0
    assert r["equal"]  # every exchanged value of every step, bit for bit
    # it trots: the body height moved (the buffers are not all constant)
    assert r["distinct"] == n + 1
    per_step = (r["t_out"] - r["t_in"]) / n
    print(f"worker: {1e6 * r['t_in'] / n:.0f} us/step in process, "
          f"{1e6 * r['t_out'] / n:.0f} us/step through the worker ({1e6 * per_step:+.0f} us)")


def _slave(d: Path, log: list[str]) -> tuple[FMU2Slave, object]:
    md = read_model_description(str(d))
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(lambda env, name, status, cat, msg:
                                       log.append(msg.decode()))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(d),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="p")
    fmu.instantiate(callbacks=cb)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    q = [v.valueReference for v in md.modelVariables if v.name.startswith("q[")]
    fmu._cb = cb  # the logger lives as long as the instance
    return fmu, q


def _steps(fmu: FMU2Slave, t: float, n: int, q: list[int]) -> np.ndarray:
    out = []
    for k in range(n):
        fmu.doStep(t + k * H, H)  # raises unless OK
        out.append(fmu.getReal(q))
    return np.array(out)


def states(mode: str, d: Path, blob: bytes | None = None) -> dict:
    os.environ["QUADCOSIM_FMU_PROCESS"] = mode
    log: list[str] = []
    fmu, q = _slave(d, log)
    _steps(fmu, 0.0, 50, q)
    s = fmu.getFMUstate()
    serial = bytes(fmu.serializeFMUstate(s))
    first = _steps(fmu, 0.05, 50, q)
    fmu.setFMUstate(s)
    again = _steps(fmu, 0.05, 50, q)
    restored = None
    if blob is not None:  # a state serialized in the other mode
        t = fmu.deSerializeFMUstate(blob)
        fmu.setFMUstate(t)
        restored = _steps(fmu, 0.05, 50, q)
        fmu.freeFMUstate(t)
    fmu.freeFMUstate(s)
    fmu.terminate()
    fmu.freeInstance()
    return {"serial": serial, "first": first, "again": again, "restored": restored}


def states_pair(d: str) -> dict:
    """FMU states in process, then through the worker (in one fresh host)."""
    inside = states("inprocess", Path(d))
    outside = states("worker", Path(d), inside["serial"])
    return {"workers_left": len(workers()), "size": len(outside["serial"]),
            "same_serial": outside["serial"] == inside["serial"],
            "replay": [r["first"].tobytes() == r["again"].tobytes() for r in (inside, outside)],
            "same_run": outside["first"].tobytes() == inside["first"].tobytes(),
            "restored": outside["restored"].tobytes() == inside["first"].tobytes(),
            "moved": bool((inside["first"][0] != inside["first"][-1]).any())}


def test_fmu_states_through_the_worker(plant_dir):
    r = in_fresh_process(f"states_pair({str(plant_dir)!r})")
    assert r["workers_left"] == 0
    assert r["size"] > 1000
    assert r["same_serial"]  # the serialized state: the same bytes
    assert r["replay"] == [True, True]  # restored and continued: the same bits, both paths
    assert r["same_run"] and r["restored"] and r["moved"]


def test_dead_or_hung_worker_is_an_error_not_a_crash(plant_dir, monkeypatch):
    monkeypatch.setenv("QUADCOSIM_FMU_PROCESS", "worker")
    monkeypatch.setenv("QUADCOSIM_FMU_WORKER_TIMEOUT", "1")
    for how in (signal.SIGKILL, signal.SIGSTOP):
        log: list[str] = []
        fmu, q = _slave(plant_dir, log)
        (pid,) = workers()
        last = list(_steps(fmu, 0.0, 3, q)[-1])
        os.kill(pid, how)
        t0 = time.monotonic()
        with pytest.raises(Exception, match="fmi2DoStep failed"):
            fmu.doStep(3 * H, H)
        waited = time.monotonic() - t0
        errors = [m for m in log if "worker process" in m]
        if how == signal.SIGKILL:
            assert waited < 1.0
            assert errors == [f"fmi2DoStep: the FMU's worker process (pid {pid}) was killed by "
                              "signal 9 (Killed)"], log
        else:
            assert 0.9 < waited < 5.0
            assert errors == [f"fmi2DoStep: the FMU's worker process (pid {pid}) did not answer "
                              "within 1 s (QUADCOSIM_FMU_WORKER_TIMEOUT): it was stopped"], log
        # the error state allows reads: the values of the last step, from the exchange
        assert fmu.getReal(q) == last
        with pytest.raises(Exception, match="fmi2GetFMUstate failed"):
            fmu.getFMUstate()  # the binary lets it through; the worker is gone
        assert log[-1].endswith("this instance can only be freed")
        fmu.freeInstance()
        assert not workers()


def test_worker_ends_with_its_host(plant_dir, tmp_path):
    host = tmp_path / "host.py"
    host.write_text(
        "import os, sys, time\n"
        "from fmpy import read_model_description\n"
        "from fmpy.fmi2 import FMU2Slave\n"
        f"d = {str(plant_dir)!r}\n"
        "md = read_model_description(d)\n"
        "fmu = FMU2Slave(guid=md.guid, unzipDirectory=d, "
        "modelIdentifier=md.coSimulation.modelIdentifier, instanceName='p')\n"
        "fmu.instantiate()\n"
        "print('ready', flush=True)\n"
        "time.sleep(600)\n")
    env = {**os.environ, "QUADCOSIM_FMU_PROCESS": "worker"}
    p = subprocess.Popen([sys.executable, str(host)], stdout=subprocess.PIPE, env=env,
                         text=True)
    try:
        assert p.stdout.readline().strip() == "ready"
        kids = [int(e.name) for e in Path("/proc").iterdir() if e.name.isdigit()
                and _ppid(e) == p.pid]
        assert len(kids) == 1
        p.kill()
        p.wait(10)
        for _ in range(200):  # the life pipe closes with the host: the worker ends
            if not Path(f"/proc/{kids[0]}").exists() or _state(kids[0]) == "Z":
                break
            time.sleep(0.05)
        assert not Path(f"/proc/{kids[0]}").exists() or _state(kids[0]) == "Z"
    finally:
        p.kill()


def _ppid(entry: Path) -> int:
    try:
        return int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
    except (OSError, ValueError, IndexError):
        return -1


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return "gone"


def every_status(mode: str, monkeypatch, status_py) -> list:
    """What QcStatusPy (tests/fmus/qc_status_py_fmu.py) answers, with its log, to strings,
    a Python-getter Real, an Integer input, and a step in each of its modes (a fresh instance
    per mode: Error and Fatal end one)."""
    from fmpy.fmi2 import fmi2Terminated
    from fmus.fmi_slave import LoggedSlave, status

    monkeypatch.setenv("QUADCOSIM_FMU_PROCESS", mode)
    md, d = status_py
    ref = {v.name: v.valueReference for v in md.modelVariables}
    seen = []
    for step_mode in range(8):
        s = LoggedSlave(md, d, "QcStatusPy")
        f = s.fmu
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.setString([ref["label"]], ["wörker %d"])
        f.setReal([ref["gain"]], [2.5])
        f.exitInitializationMode()
        f.doStep(0.0, 0.1)
        f.setInteger([ref["mode"]], [step_mode])
        st = status(f.fmi2DoStep, f.component, 0.1, 0.1, 1)  # the raw call: Warning too
        ended = status(f.getBooleanStatus, fmi2Terminated) if st == 2 else None
        values = (f.getString([ref["label"]]), f.getReal([ref["gain"], ref["y"]]),
                  f.getBoolean([ref["flag"]])) if st < 3 else None
        seen.append((step_mode, st, ended, values, s.log))
        s.free()
    return seen


def test_statuses_logs_strings_through_the_worker(status_py, monkeypatch):
    inside = every_status("inprocess", monkeypatch, status_py)
    outside = every_status("worker", monkeypatch, status_py)
    assert not workers()
    assert [r[1] for r in outside] == [0, 1, 2, 3, 4, 3, 2, 0]  # OK ... Fatal, Error, Discard
    assert outside[0][3] == ([b"w\xc3\xb6rker %d"], [2.5, 0.5], [False])
    assert any("100% of wörker %d at %d %s" in m for _, _, m in outside[7][4])
    assert any("ZeroDivisionError" in m for _, _, m in outside[5][4])
    assert outside == inside  # statuses, values and every log line, in order


def test_c_host_and_fmi3_through_the_worker(plant_dir, c_host, tmp_path):
    """A plain C host under ``env -i`` (no Python in the process) forced to the worker: the
    plant's q[3] of 0.2 s the same bytes as in process; the FMI 3.0 plant in FMPy likewise."""
    from quadcosim.cosim.paths import DEFAULT_FMU3_DIR

    host = c_host
    md = read_model_description(str(plant_dir))
    q3 = next(v.valueReference for v in md.modelVariables if v.name == "q[3]")
    wiring = tmp_path / "w.txt"
    wiring.write_text(f"unit plant {plant_dir} {md.coSimulation.modelIdentifier} {md.guid}\n"
                      f"watch plant {q3}\n")
    out = {}
    for mode in ("inprocess", "worker"):
        p = subprocess.run(["env", "-i", f"QUADCOSIM_FMU_PROCESS={mode}", str(host),
                            str(wiring), str(tmp_path / f"{mode}.csv"), "200", str(H)],
                           capture_output=True, text=True, timeout=600)
        assert p.returncode == 0, p.stderr[-3000:]
        out[mode] = (tmp_path / f"{mode}.csv").read_bytes()
    assert out["worker"] == out["inprocess"]
    assert len(out["worker"].splitlines()) == 202  # the header, t0 and 200 steps
    fmu3 = build_fmu(FMU_SPECS["plant"], DEFAULT_FMU3_DIR, fmi_version="3.0")
    r = in_fresh_process(f"fmi3_pair({str(fmu3)!r})")
    assert r == {"rows": 21, "equal": True, "workers_left": 0}


def test_a_c_host_runs_two_plants_in_process(plant_dir, c_host, tmp_path):
    """Unforced, a C host's second plant instance finds Python already started by the first:
    it is the FMU's own runtime, the very build, so it runs in process too (no worker is
    started: strace sees no exec of MODEL_worker), and the two plants give the same q[3]. The
    build record names only the core extensions the FMU carries (exudyn's module the plant
    never imports is left out of its runtime, and of the record)."""
    import shutil

    if not shutil.which("strace"):
        pytest.skip("no strace (apt-get install strace)")
    record = (plant_dir / "resources" / "runtime_build.cfg").read_text().splitlines()
    site = plant_dir / "resources" / "python" / "lib" / "python3.11" / "site-packages"
    modules = [ln.split()[0][len("module="):] for ln in record if ln.startswith("module=")]
    assert "numpy" in modules and "exudyn" in modules, record
    for ln in record:
        if ln.startswith("module="):
            name, rel, _ = ln[len("module="):].split()
            assert (site / name / rel).is_file(), ln
    md = read_model_description(str(plant_dir))
    q3 = next(v.valueReference for v in md.modelVariables if v.name == "q[3]")
    unit = f"{plant_dir} {md.coSimulation.modelIdentifier} {md.guid}"
    wiring = tmp_path / "w.txt"
    wiring.write_text(f"unit one {unit}\nunit two {unit}\nwatch one {q3}\nwatch two {q3}\n")
    trace = tmp_path / "trace.txt"
    p = subprocess.run(["env", "-i", "strace", "-f", "-e", "trace=execve", "-o", str(trace),
                        str(c_host), str(wiring), str(tmp_path / "out.csv"), "50", str(H)],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    execs = [ln for ln in trace.read_text().splitlines() if "execve(" in ln]
    assert len(execs) == 1 and not [ln for ln in execs if "_worker" in ln], execs
    rows = (tmp_path / "out.csv").read_text().splitlines()[1:]
    assert len(rows) == 51 and all(r.split(",")[1] == r.split(",")[2] for r in rows), rows[-1]


def fmi3_pair(fmu: str) -> dict:
    """The FMI 3.0 plant simulated by FMPy in process, then through the worker."""
    from fmpy import simulate_fmu

    runs = {}
    for mode in ("inprocess", "worker"):
        os.environ["QUADCOSIM_FMU_PROCESS"] = mode
        runs[mode] = simulate_fmu(fmu, stop_time=0.2, output_interval=0.01)
    return {"rows": len(runs["worker"]), "workers_left": len(workers()),
            "equal": runs["worker"].tobytes() == runs["inprocess"].tobytes()}


def test_auto_shares_only_the_very_same_build(status_py, tmp_path, monkeypatch):
    """Unforced, this interpreter (the FMU's build) runs the unit in process; the same FMU
    whose runtime_build.cfg records another numpy, or another Python build, runs it in a
    worker (each copy is a library of its own: the answer is kept per loaded MODEL.so)."""
    import shutil

    from fmus.fmi_slave import LoggedSlave

    monkeypatch.delenv("QUADCOSIM_FMU_PROCESS", raising=False)
    md, d = status_py
    cfg = (Path(d) / "resources" / "runtime_build.cfg").read_text()
    assert f"python={sys.version}\n" in cfg and "module=numpy _core/" in cfg
    numpy_line = next(ln for ln in cfg.splitlines() if ln.startswith("module=numpy "))
    variants = {"same": cfg,
                "numpy": cfg.replace(numpy_line, numpy_line[:-64] + "0" * 64),
                "python": cfg.replace(f"python={sys.version}", "python=3.11.2 (main)")}
    found = {}
    for name, text in variants.items():
        copy = tmp_path / name
        # binaries copied, not linked: the loader hands back a library this process loaded
        # before when the file is the same inode, with the answer that library kept
        shutil.copytree(d, copy, copy_function=lambda a, b: (
            shutil.copy2 if f"{os.sep}binaries{os.sep}" in a else os.link)(a, b))
        (copy / "resources" / "runtime_build.cfg").unlink()
        (copy / "resources" / "runtime_build.cfg").write_text(text)
        before = set(workers())
        s = LoggedSlave(md, str(copy), "QcStatusPy")
        found[name] = len(set(workers()) - before)
        s.free()
        assert set(workers()) <= before  # freed with its instance
    assert found == {"same": 0, "numpy": 1, "python": 1}


def test_worker_that_cannot_start_python_is_one_line(status_py, tmp_path, monkeypatch):
    """The worker's failure to start the FMU's Python: fmi2Instantiate fails with the one line
    a host without Python gets, saying where it happened; no worker is left."""
    import shutil

    monkeypatch.setenv("QUADCOSIM_FMU_PROCESS", "worker")
    d = status_py[1]
    copy = tmp_path / "broken"
    shutil.copytree(d, copy, copy_function=os.link)
    cfg = copy / "resources" / "python.cfg"
    text = "\n".join("libpython=python/lib/gone.so" if ln.startswith("libpython=") else ln
                     for ln in cfg.read_text().splitlines()) + "\n"
    cfg.unlink()
    cfg.write_text(text)
    log: list[str] = []
    with pytest.raises(Exception, match="instantiate"):
        _slave(copy, log)
    gone = copy / "resources" / "python" / "lib" / "gone.so"
    assert len(log) == 1 and log[0].startswith("fmi2Instantiate: cannot start Python 3.11: "
                                               f"{gone} is missing"), log
    assert log[0].endswith("(in the FMU's worker process)")
    assert not workers()


def test_bad_mode_is_named(plant_dir, monkeypatch):
    monkeypatch.setenv("QUADCOSIM_FMU_PROCESS", "outside")
    log: list[str] = []
    with pytest.raises(Exception, match="instantiate"):
        _slave(plant_dir, log)
    assert log == ["fmi2Instantiate: QUADCOSIM_FMU_PROCESS=outside: expected worker, "
                   "inprocess or auto (the default)"]
