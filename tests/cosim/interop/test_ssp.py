"""SSP 1.0: ``quadcosim export-ssp``, the archive against the SSP XSD, FMPy's SSP reader,
libcosim's SSP loader, ``quadcosim run --system FILE.ssp`` and the reader's error messages."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile

import numpy as np
import pytest
from fmpy.ssp.ssd import read_ssd
from fmpy.util import read_csv
from quadcosim.cosim.config.load import load_system
from quadcosim.cosim.config.ssp import SSD_FILE, load_ssp, validate_ssd, validate_ssv
from quadcosim.cosim.errors import ConfigError
from quadcosim.cosim.export.builder import ROOT
from quadcosim.cosim.interop.libcosim import compare_results, run_master
from quadcosim.cosim.interop.ssp import export_ssp
from quadcosim.cosim.master.core import Master

N_CONNECTIONS = 18 + 18 + 4 + 12  # q, dq, contact -> controller; T -> plant


def quadcosim(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "quadcosim", *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout,
                          env=dict(os.environ))


@pytest.fixture(scope="module")
def trot_ssp(tmp_path_factory, plant_fmu):
    return export_ssp(load_system("trot"), tmp_path_factory.mktemp("ssp") / "trot.ssp")


def test_archive_layout_and_schema(trot_ssp):
    with zipfile.ZipFile(trot_ssp) as z:
        assert sorted(z.namelist()) == [SSD_FILE, "resources/QuadrupedPlant.fmu",
                                        "resources/RaibertController.fmu",
                                        "resources/controller.ssv", "resources/plant.ssv"]
        assert validate_ssd(z.read(SSD_FILE)) == []
        for ssv in ("resources/plant.ssv", "resources/controller.ssv"):
            assert validate_ssv(z.read(ssv), ssv) == []
        # the FMUs are the built files, byte for byte
        assert z.read("resources/QuadrupedPlant.fmu") == \
            load_system("trot").units["plant"].fmu.read_bytes()
    broken = validate_ssd(b'<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/'
                          b'SSP1/SystemStructureDescription" name="x"/>', "x.ssd")
    assert broken[0].startswith("x.ssd:1: Element '{http://ssp-standard.org/SSP1/"
                                "SystemStructureDescription}SystemStructureDescription': ")


def test_fmpy_reads_the_archive(trot_ssp):
    ssd = read_ssd(str(trot_ssp))  # FMPy validates the SSD and every .ssv against the XSD
    assert ssd.version == "1.0" and ssd.name == "trot"
    comps = {c.name: c for c in ssd.system.elements}
    assert {n: c.source for n, c in comps.items()} == {
        "plant": "resources/QuadrupedPlant.fmu", "controller": "resources/RaibertController.fmu"}
    assert len(ssd.system.connections) == N_CONNECTIONS
    kinds = [c.kind for c in comps["plant"].connectors]
    assert (kinds.count("input"), kinds.count("output")) == (31, 80)
    params = {p.name: p for p in comps["plant"].parameterBindings[0].parameterValues[0].parameters}
    # every entry of params/mech.toml but ground.mu = inf, the FMU's own start value (libcosim
    # cannot read an xs:double INF)
    assert len(params) == 100 and "ground.mu" not in params
    assert (params["body.mass"].type, float(params["body.mass"].value)) == ("Real", 10.0)
    assert params["integrator.split_touchdown"].type == "Boolean"
    ctrl = {p.name: p for p in comps["controller"].parameterBindings[0].parameterValues[0]
            .parameters}
    assert (ctrl["control.gain_set"].type, ctrl["control.gain_set"].value) == ("String", "tuned")


def test_round_trip_keeps_the_system(trot_ssp):
    original = load_system("trot")
    back = load_ssp(trot_ssp)
    assert back.source == trot_ssp and back.name == "trot"
    assert {n: u.role for n, u in back.units.items()} == {"plant": "plant",
                                                          "controller": "controller"}
    assert (back.step, back.stop_time, back.scheme, back.fall, back.output_interval) == \
        (1e-3, 10.0, "jacobi", original.fall, 1)
    assert not back.auto_connect
    assert set(back.connections) == set(_connections(original))
    assert back.units["plant"].start["body.mass"] == 10.0
    assert back.units["plant"].start["initial.q[3]"] == pytest.approx(0.3801342)
    assert back.units["controller"].start["control.sample_period"] == 1e-3
    # the exported FMU is a copy inside the extraction cache, identical to the original
    assert back.units["plant"].fmu.read_bytes() == original.units["plant"].fmu.read_bytes()


def _connections(system):
    m = Master(system)
    m.check()
    return m.connections


def test_run_from_ssp_is_the_run_from_toml(plant_fmu, tmp_path):
    ssp = tmp_path / "stand.ssp"
    p = quadcosim("export-ssp", "--system", "stand", "--set", "plant.initial.q[4]=0.05",
                  "--out", ssp)
    assert p.returncode == 0 and p.stdout.strip() == str(ssp), p.stderr
    for src, out in ((ssp, tmp_path / "from-ssp"), ("stand", tmp_path / "from-toml")):
        args = ["run", "--system", src, "--stop-time", 0.3, "--out", out, "--no-plots"]
        if src == "stand":
            args += ["--set", "plant.initial.q[4]=0.05"]
        p = quadcosim(*args)
        assert p.returncode == 0, p.stderr
        assert "completed: t = 0.3 s of 0.3 s" in p.stdout
    a = (tmp_path / "from-ssp" / "results.csv").read_bytes()
    assert a == (tmp_path / "from-toml" / "results.csv").read_bytes()
    r = read_csv(tmp_path / "from-ssp" / "results.csv")
    assert r["q[4]"][0] == 0.05  # the --set roll start went through the .ssv


def test_libcosim_runs_our_ssp_bit_identically(plant_fmu, tmp_path):
    """libcosim's own SSP loader (components, connections, .ssv values) on our archive."""
    pytest.importorskip("libcosimpy")
    system = load_system("stand")
    h = 1.0 / 512  # see tests/cosim/interop/test_libcosim.py
    for target in ("plant.integrator.inner_step", "controller.control.sample_period"):
        system.set_start(target, h)
    ssp = export_ssp(system, tmp_path / "stand512.ssp", stop_time=0.5, step=h)
    out = tmp_path / "lc"
    p = quadcosim("run-libcosim", "--system", ssp, "--out", out)
    assert p.returncode == 0, p.stderr
    assert "completed under libcosim: t = 0.5 s, step 1953125 ns" in p.stdout
    theirs = read_csv(out / "results.csv")
    ours, status = run_master(load_ssp(ssp))
    cmp = compare_results(ours, theirs)
    assert status == "completed" and cmp.rows == 257 and cmp.identical
    assert theirs["q[3]"][-1] == pytest.approx(0.3705, abs=2e-3)
    np.testing.assert_array_equal(theirs["time"], np.arange(257) * h)


def _rezip(src, dst, replace=None, drop=()):
    with zipfile.ZipFile(src) as zi, zipfile.ZipFile(dst, "w") as zo:
        for n in zi.namelist():
            if n in drop:
                continue
            data = zi.read(n)
            if replace and n == SSD_FILE:
                data = replace(data)
            zo.writestr(n, data)
    return dst


def test_reader_errors_name_the_problem(trot_ssp, tmp_path):
    bad = tmp_path / "corrupt.ssp"
    bad.write_bytes(trot_ssp.read_bytes()[:1000])
    with pytest.raises(ConfigError, match=r"corrupt\.ssp is not an SSP archive \(not a zip "
                                          r"file\)$"):
        load_ssp(bad)
    no_ssd = _rezip(trot_ssp, tmp_path / "no-ssd.ssp", drop=(SSD_FILE,))
    with pytest.raises(ConfigError, match=r"no-ssd\.ssp is not an SSP archive: no "
                                          r"SystemStructure\.ssd$"):
        load_ssp(no_ssd)
    invalid = _rezip(trot_ssp, tmp_path / "invalid.ssp",
                     replace=lambda d: d.replace(b' version="1.0"', b"", 1))
    with pytest.raises(ConfigError, match=r"invalid\.ssp: SystemStructure\.ssd:2: Element .*"
                                          r"The attribute 'version' is required but missing\. "
                                          r"\(SSP 1\.0 schema; 1 problem\(s\)\)"):
        load_ssp(invalid)
    scaled = _rezip(trot_ssp, tmp_path / "scaled.ssp", replace=lambda d: d.replace(
        b'endConnector="T[1]" />',
        b'endConnector="T[1]"><ssc:LinearTransformation factor="2"/></ssd:Connection>', 1))
    with pytest.raises(ConfigError, match=r"Connection controller\.T\[1\] -> plant\.T\[1\]: "
                                          r"transformations are not supported$"):
        load_ssp(scaled)
    missing = _rezip(trot_ssp, tmp_path / "missing.ssp", drop=("resources/StandPD.fmu",
                                                              "resources/RaibertController.fmu"))
    with pytest.raises(ConfigError, match=r"Component 'controller': source "
                                          r"'resources/RaibertController\.fmu' is not a file in "
                                          r"the archive$"):
        load_ssp(missing)
    nan_fall = _rezip(trot_ssp, tmp_path / "nan-fall.ssp", replace=lambda d: d.replace(
        b'minHeight="0.15"', b'minHeight="NaN"', 1))
    # the system an SSP describes goes through the one validator of system files: the same
    # setting refused with the same words as in a TOML
    with pytest.raises(ConfigError, match=r"nan-fall\.ssp: fall\.min_height = nan: expected a "
                                          r"finite number$"):
        load_ssp(nan_fall)
    interval = _rezip(trot_ssp, tmp_path / "interval.ssp", replace=lambda d: d.replace(
        b'outputInterval="1"', b'outputInterval="0"', 1))
    with pytest.raises(ConfigError, match=r"interval\.ssp: output\.interval = 0: expected an "
                                          r"integer >= 1$"):
        load_ssp(interval)
    p = quadcosim("run", "--system", bad)
    assert p.returncode == 1
    assert p.stderr.strip().splitlines() == [
        f"quadcosim run: error: {bad} is not an SSP archive (not a zip file)"]
