"""The master with FMI 3.0 co-simulation units beside FMI 2.0 ones: our units built both ways
trot bit-identically in every mix; arrays are seen element by element; what the master does
not run is refused in one line."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmus import BUILD_DIR, SOURCES
from quadcosim.cosim.config.load import load_system
from quadcosim.cosim.config.scenario import load_scenario
from quadcosim.cosim.config.system import Connection, system_from_dict
from quadcosim.cosim.errors import ConfigError
from quadcosim.cosim.export.builder import FMU_SPECS, FmuSpec, build_fmu
from quadcosim.cosim.fmi.fmu_file import load_description
from quadcosim.cosim.interop.libcosim import run_libcosim
from quadcosim.cosim.interop.ssp import export_ssp
from quadcosim.cosim.master.core import Master
from quadcosim.cosim.paths import DEFAULT_FMU3_DIR
from quadcosim.cosim.run.runner import RunRequest, run

STOP = 1.0


@pytest.fixture(scope="module")
def fmu3() -> dict[str, Path]:
    return {name: build_fmu(spec, DEFAULT_FMU3_DIR, fmi_version="3.0")
            for name, spec in FMU_SPECS.items()}


def _trot(tmp: Path, plant: Path | None, controller: Path | None, scheme: str = "jacobi",
          scenario=None) -> bytes:
    system = load_system("trot")
    system.scheme = scheme
    if plant:
        system.replace_fmu("plant", plant)
    if controller:
        system.replace_fmu("controller", controller)
    result = run(RunRequest(system=system, scenario=scenario, stop_time=STOP, out_dir=tmp,
                            plots=False))
    assert result.summary["status"] == "completed"
    return (tmp / "results.csv").read_bytes()


@pytest.mark.parametrize("mix", ["plant", "controller", "both"])
def test_every_mix_trots_bit_identically(plant_fmu, fmu3, tmp_path, mix):
    reference = _trot(tmp_path / "fmi2", None, None)
    plant = fmu3["plant"] if mix in ("plant", "both") else None
    controller = fmu3["raibert"] if mix in ("controller", "both") else None
    assert _trot(tmp_path / mix, plant, controller) == reference


def test_gauss_seidel_and_a_push_scenario_with_fmi3_units(plant_fmu, fmu3, tmp_path):
    assert _trot(tmp_path / "gs3", fmu3["plant"], fmu3["raibert"], "gauss-seidel") == \
        _trot(tmp_path / "gs2", None, None, "gauss-seidel")
    push = load_scenario("push")  # events on F_ext and the kick inputs: single elements
    assert _trot(tmp_path / "push3", fmu3["plant"], None, scenario=push) == \
        _trot(tmp_path / "push2", None, None, scenario=push)


def test_arrays_are_elements_and_keep_their_other_values(fmu3):
    md = load_description(fmu3["plant"], "plant")
    names = [v.name for v in md.modelVariables]
    assert names[names.index("q[1]"):names.index("q[1]") + 18] == [f"q[{i}]" for i in
                                                                    range(1, 19)]
    q3 = next(v for v in md.modelVariables if v.name == "q[3]")
    assert (q3.type, q3.causality, q3.fmi3_type, q3.element, q3.size) == \
        ("Real", "output", "Float64", 2, 18)
    system = load_system("trot")
    system.replace_fmu("plant", fmu3["plant"])
    with Master(system) as m:
        m.initialize()
        plant = m.units["plant"]
        assert plant.fmi_version == "3.0" and m._engine is not None  # from C, FMI 3.0 too
        vr = plant.variables["F_ext[2]"].valueReference
        plant.set_values("Real", [vr], [5.0])  # one element: F_ext[1], F_ext[3] unchanged
        assert plant.get_values("Real", [plant.variables["q[3]"].valueReference]) == \
            [pytest.approx(m.out_ports["plant"]["Real"].values[2])]
        held = plant.held(plant.variables["F_ext[1]"].fmi3_vr)
        assert held.tolist() == [0.0, 5.0, 0.0]
        m.run()


def test_whole_arrays_connect_to_arrays_and_to_fmi2_vectors(plant_fmu, fmu3, tmp_path):
    reference = _trot(tmp_path / "fmi2", None, None)
    names = ("q", "dq", "contact")
    for plant, controller in ((fmu3["plant"], None), (fmu3["plant"], fmu3["raibert"]),
                              (None, None)):
        system = load_system("trot")
        system.auto_connect = False
        system.connections = [Connection("plant", n, "controller", n) for n in names] + [
            Connection("controller", "T", "plant", "T")]
        if plant:
            system.replace_fmu("plant", plant)
        if controller:
            system.replace_fmu("controller", controller)
        out = tmp_path / f"run-{bool(plant)}-{bool(controller)}"
        run(RunRequest(system=system, stop_time=STOP, out_dir=out, plots=False))
        assert (out / "results.csv").read_bytes() == reference
    system.connections = [Connection("plant", "q", "controller", "T")]
    with pytest.raises(ConfigError, match=r"plant.q has 18 element\(s\), controller.T has 12"):
        Master(system).check()


def test_snapshot_restore_continues_bit_identically_with_fmi3(fmu3):
    system = load_system("trot")
    system.replace_fmu("plant", fmu3["plant"])
    system.replace_fmu("controller", fmu3["raibert"])
    with Master(system, stop_time=0.2) as m:
        m.initialize()
        for _ in range(50):
            m.step()
        snap = m.save_state()
        for _ in range(50):
            m.step()
        first = m.out_ports["plant"]["Real"].values.copy()
        m.restore_state(snap)
        for _ in range(50):
            m.step()
        assert np.array_equal(m.out_ports["plant"]["Real"].values, first)
        m.free_state(snap)


def test_a_unit_that_ends_the_simulation_in_fmi3(tmp_path):
    fmu = build_fmu(FmuSpec(SOURCES / "qc_status_py_fmu.py", ()), BUILD_DIR / "fmi3",
                    fmi_version="3.0")
    system = system_from_dict({"stop_time": 0.2, "step": 0.01,
                               "units": {"st": {"fmu": str(fmu)}}})
    with Master(system) as m:
        m.initialize()
        for _ in range(5):
            m.step()
        st = m.units["st"]
        st.set_values("Integer", [st.variables["mode"].valueReference], [6])
        m.step()
        assert m.state == "terminated" and m.end_time == pytest.approx(0.05)
        assert st.get_values("Real", [st.variables["y"].valueReference]) == \
            [pytest.approx(0.05)]


def _with_description(src: Path, dest: Path, edit) -> Path:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = edit(data.decode()).encode()
            zout.writestr(item, data)
    return dest


def test_what_the_master_does_not_run_is_refused_in_one_line(fmu3, tmp_path):
    src = fmu3["standpd"]
    clocked = _with_description(src, tmp_path / "clock.fmu", lambda x: x.replace(
        "<ModelVariables>", '<ModelVariables>\n    <Clock name="tick" valueReference="999" '
        'causality="input" intervalVariability="constant" intervalDecimal="0.1"/>', 1))
    with pytest.raises(ConfigError, match=r"unit 'c': FMI 3.0 variable 'tick' is a Clock"):
        load_description(clocked, "c")
    me = _with_description(src, tmp_path / "me.fmu", lambda x: x.replace(
        "<CoSimulation", "<ModelExchange").replace("hasEventMode=\"false\" ", ""))
    with pytest.raises(ConfigError, match="no co-simulation interface"):
        load_description(me, "c")
    system = load_system("stand")
    system.replace_fmu("controller", src)
    with pytest.raises(ConfigError, match=r"FMI 3\.0 FMUs; libcosim runs FMI 2\.0 FMUs only"):
        run_libcosim(system, stop_time=0.01)


def test_arrays_sized_by_a_structural_parameter(plant_fmu, fmu3, tmp_path):
    def structural(xml: str) -> str:
        xml = xml.replace('<Dimension start="12" />', '<Dimension valueReference="998" />', 1)
        return xml.replace("<ModelVariables>", '<ModelVariables>\n    <UInt64 name="nT" '
                           'valueReference="998" causality="structuralParameter" '
                           'variability="fixed" start="12"/>', 1)

    fmu = _with_description(fmu3["standpd"], tmp_path / "StandPD.fmu", structural)
    md = load_description(fmu, "c")
    assert [v.name for v in md.modelVariables if v.name.startswith("T[")] == \
        [f"T[{i}]" for i in range(1, 13)]
    system = load_system("stand")
    system.replace_fmu("controller", fmu)
    result = run(RunRequest(system=system, stop_time=0.2, out_dir=tmp_path / "a", plots=False))
    assert result.summary["status"] == "completed"
    reference = run(RunRequest(system=load_system("stand"), stop_time=0.2,
                               out_dir=tmp_path / "b", plots=False))
    assert reference.summary["status"] == "completed"
    assert (tmp_path / "a" / "results.csv").read_bytes() == \
        (tmp_path / "b" / "results.csv").read_bytes()
    system.units["controller"].set_start("nT", 6, "test")
    with pytest.raises(ConfigError, match="nT: a structural parameter stays at its start"):
        with Master(system) as m:
            m.initialize()


def test_ssp_export_carries_fmi3_units(plant_fmu, fmu3, tmp_path):
    system = load_system("trot")
    system.replace_fmu("plant", fmu3["plant"])
    ssp = export_ssp(system, tmp_path / "trot3.ssp")
    with zipfile.ZipFile(ssp) as z:
        assert "resources/QuadrupedPlant.fmu" in z.namelist()
        ssd = z.read("SystemStructure.ssd").decode()
    assert 'name="q[3]"' in ssd  # an FMI 3.0 array's elements are SSP 1.0 connectors
    again = run(RunRequest(system=load_system(ssp), stop_time=STOP, out_dir=tmp_path / "ssp",
                           plots=False))
    assert again.summary["status"] == "completed"
    assert (tmp_path / "ssp" / "results.csv").read_bytes() == _trot(tmp_path / "fmi2", None,
                                                                     None)


def test_info_and_validate_show_fmi3(fmu3):
    exe = [sys.executable, "-m", "quadcosim"]
    p = subprocess.run([*exe, "info", str(fmu3["plant"])], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert "FMI 3.0 co-simulation" in p.stdout and "meets the plant contract" in p.stdout
    assert "binaries: x86_64-linux" in p.stdout
    p = subprocess.run([*exe, "validate", str(fmu3["raibert"]), "--role", "controller"],
                       capture_output=True, text=True)
    assert p.returncode == 0 and "FMPy validation: no problems" in p.stdout, p.stdout
