"""Shared fixtures: the FMUs the master tests run, each built once per session.

pythonfmu test FMUs (``tests/fmus/qc_*_fmu.py``) and the plain-C ``QcStatus`` FMU are built
into ``build/test-fmu/`` with the same up-to-date stamps as ``quadcosim build``, so a second
session reuses them; the plant FMU comes from ``build/fmu/`` (built if missing or stale).

Tests marked ``long`` (``@pytest.mark.long``, or ``pytest.param(..., marks=pytest.mark.long)``)
run only with ``QUADCOSIM_LONG_TESTS=1`` (``.ci/run`` sets it; ``make test`` alone does not):
the longer variants of a check whose short stand-in stays in the default suite.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from fmus import BUILD_DIR, SOURCES, NoCompilerError, build_c_fmu, build_c_program
from fmus.known_map import known_matrix
from quadcosim.cosim.export.builder import FMU_SPECS, FmuSpec, build_fmu
from quadcosim.plant.quadruped.params import load_mech

#: short name -> script of the pythonfmu test FMUs
PY_TEST_FMUS = {
    "linear": "qc_linear_fmu.py",
    "echo": "qc_echo_fmu.py",
    "faulty": "qc_faulty_fmu.py",
    "stand_pd": "qc_stand_pd_fmu.py",
    "blind": "qc_blind_controller_fmu.py",
}

_STATUS_XML = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="QcStatus" guid="{guid}"
    description="returns a chosen status from fmi2DoStep" generationTool="quadcosim tests"
    variableNamingConvention="structured" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="QcStatus" canHandleVariableCommunicationStepSize="true"/>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.01"/>
  <ModelVariables>
    <ScalarVariable name="y" valueReference="0" causality="output" variability="continuous"
        initial="exact"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="status" valueReference="1" causality="parameter" variability="fixed"
        initial="exact"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="fail_time" valueReference="2" causality="parameter"
        variability="fixed" initial="exact"><Real start="0.05"/></ScalarVariable>
    <ScalarVariable name="u" valueReference="3" causality="input" variability="continuous">
        <Real start="0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="1" dependencies=""/></Outputs>
    <InitialUnknowns><Unknown index="1"/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


#: whether the tests marked ``long`` run (``QUADCOSIM_LONG_TESTS=1``)
LONG_TESTS = os.environ.get("QUADCOSIM_LONG_TESTS") == "1"


def pytest_collection_modifyitems(config, items) -> None:
    """Skip the ``long`` tests unless ``QUADCOSIM_LONG_TESTS=1``, saying how to run them."""
    if LONG_TESTS:
        return
    skip = pytest.mark.skip(reason="a longer variant: QUADCOSIM_LONG_TESTS=1")
    for item in items:
        if "long" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(scope="session")
def status_py(tmp_path_factory) -> tuple:
    """(model description, extracted folder) of the Python test unit ``QcStatusPy``
    (``tests/fmus/qc_status_py_fmu.py``) built with our FMU binary."""
    from fmpy import extract, read_model_description

    fmu = build_fmu(FmuSpec(SOURCES / "qc_status_py_fmu.py", ()), BUILD_DIR)
    return read_model_description(str(fmu)), extract(str(fmu),
                                                     str(tmp_path_factory.mktemp("status")))


@pytest.fixture(scope="session")
def plant_fmu() -> Path:
    """The project's plant FMU (``build/fmu/QuadrupedPlant.fmu``)."""
    return build_fmu(FMU_SPECS["plant"])


@pytest.fixture(scope="session")
def test_fmus() -> dict[str, Path]:
    """Short name -> path of every pythonfmu test FMU."""
    return {name: build_fmu(FmuSpec(SOURCES / script, ()), BUILD_DIR)
            for name, script in PY_TEST_FMUS.items()}


def _c_program(name: str) -> Path:
    try:
        return build_c_program(name, SOURCES / f"{name}.c")
    except NoCompilerError as exc:
        pytest.skip(str(exc))


@pytest.fixture(scope="session")
def c_host() -> Path:
    """The plain C FMI 2.0 host (tests/fmus/c_host.c): wiring file, steps, results CSV."""
    return _c_program("c_host")


@pytest.fixture(scope="session")
def c_host3() -> Path:
    """The plain C FMI 3.0 host (tests/fmus/c_host3.c), the same command line."""
    return _c_program("c_host3")


@pytest.fixture(scope="session")
def status_fmu() -> Path:
    """The plain-C QcStatus FMU (Warning / Discard / Error / Fatal from fmi2DoStep)."""
    try:
        return build_c_fmu("QcStatus", SOURCES / "qc_status.c",
                           lambda guid: _STATUS_XML.format(guid=guid))
    except NoCompilerError as exc:
        pytest.skip(str(exc))


@pytest.fixture(scope="session")
def strict_fmus() -> dict[str, Path]:
    """The strict plain-C FMUs (``tests/fmus/qc_strict.py``): variant -> path.

    QcStrict, QcStrictDelayed, QcStrictFixed return fmi2Error for every call FMI 2.0 forbids
    and, with QC_STRICT_TRACE set, trace every call (``illegal_calls(path)`` lists the illegal).
    """
    from fmus.qc_strict import NoCompilerError, build_all

    try:
        return build_all(BUILD_DIR)
    except NoCompilerError as e:
        pytest.skip(str(e))


# ---------------------------------------------------------------------------- shared data
@pytest.fixture(scope="session")
def robot_mass() -> float:
    """The whole robot's mass (kg), from ``params/mech.toml``."""
    return load_mech().total_mass


@pytest.fixture(scope="session")
def robot_weight(robot_mass) -> float:
    """The whole robot's weight m g (N), from ``params/mech.toml``."""
    return robot_mass * load_mech().environment.gravity


@pytest.fixture(scope="session")
def map_system(tmp_path_factory) -> Path:
    """A system file: the QcMap FMU (a known linear return map, :func:`known_matrix`) as
    the only unit, h = 5 ms."""
    fmu = build_fmu(FmuSpec(SOURCES / "qc_map_fmu.py", ()), BUILD_DIR)
    a = known_matrix()
    path = tmp_path_factory.mktemp("qcmap") / "qcmap.toml"
    start = ", ".join(f'"A[{k + 1}]" = {float(x)!r}' for k, x in enumerate(a.ravel()))
    path.write_text(f'''description = "known return map"
stop_time = 10.0
step = 5.0e-3
[units.plant]
fmu = "{fmu}"
start = {{ {start} }}
[fall]
min_height = 0.15
''')
    return path
