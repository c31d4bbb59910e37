"""The plants' C kernels as built (plant.c._kernels): arguments checked before any is read or
written, bad packed grounds refused, failures reported as numba reported them, strict
compilation, no numba at run time, a module of other sources refused, and the extension in the
plant FMU."""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import numpy as np
import pytest
from quadcosim.plant.c import kernels
from quadcosim.plant.quadruped import contact as kc
from quadcosim.plant.quadruped import ground as gr
from quadcosim.plant.quadruped.model import QuadrupedPlant
from quadcosim.plant.quadruped.params import load_mech

from quadcosim import params

ROOT = Path(__file__).resolve().parents[2]
C_DIR = ROOT / "plant" / "c"
MECH = load_mech()
EXT_SUFFIX = sysconfig.get_config_var("EXT_SUFFIX")


def packed_args() -> list:
    """Valid arguments of ``packed_forces`` at the nominal stand."""
    plant = QuadrupedPlant(MECH)
    return [np.array(plant._qt), np.array(plant._qt_t), plant._par.copy(), plant._inp.copy(),
            plant._anchors.copy(), plant._anchored.copy(), np.zeros(kc.OUT_SIZE)]


def readonly(a: np.ndarray) -> np.ndarray:
    a = a.copy()
    a.flags.writeable = False
    return a


def misaligned(n: int) -> np.ndarray:
    return np.frombuffer(bytearray(8 * n + 1), dtype=np.float64, count=n, offset=1)


@pytest.mark.parametrize("index, value, error, words", [
    (0, np.zeros(18, dtype=np.int64), TypeError, "'qt' must be a float64 array"),
    (0, [0.0] * 17, ValueError, "'qt' must have 18 elements, not 17"),
    (0, [0.0] * 17 + [1], TypeError, "'qt' must hold floats, not int (item 17)"),
    (1, "qt_t", TypeError, "'qt_t' must be a float64 array, not str"),
    (2, np.zeros(kc.PAR_SIZE), ValueError, "'par': the packed ground is shorter"),
    (3, np.zeros(17), ValueError, "'inp' must have 18 elements, not 17"),
    (3, np.zeros(36)[::2], ValueError, "'inp' must be C-contiguous"),
    (3, misaligned(18), ValueError, "'inp' must be aligned"),
    (4, np.zeros((4, 3), dtype=np.float32), TypeError, "'anchors' must be a float64 array"),
    (5, np.zeros(4), TypeError, "'anchored' must be a bool array"),
    (6, readonly(np.zeros(kc.OUT_SIZE)), ValueError, "'out' must be writable"),
    (6, np.zeros(kc.OUT_SIZE + 1), ValueError, "'out' must have 74 elements, not 75"),
])
def test_a_wrong_argument_is_refused_naming_it_and_nothing_is_written(index, value, error,
                                                                      words):
    args = packed_args()
    args[index] = value
    out = args[6] if index != 6 else np.zeros(kc.OUT_SIZE)
    before = out.copy()
    with pytest.raises(error, match=words.replace("(", r"\(").replace(")", r"\)")) as exc:
        kc.packed_forces(*args)
    assert str(exc.value).startswith("packed_forces(): ")
    assert out.tobytes() == before.tobytes()


def test_argument_count_and_scalar_types_are_checked():
    with pytest.raises(TypeError, match=r"packed_forces\(\) takes 7 positional arguments "
                                        r"\(6 given\)"):
        kc.packed_forces(*packed_args()[:6])
    gv = gr.ground_vector(MECH.ground)
    with pytest.raises(TypeError, match="argument 'x' must be a real number, not str"):
        kc.terrain(gv, "0", 0.0)
    f, vs = np.zeros(3), np.zeros(3)
    with pytest.raises(TypeError, match="argument 'anchored' must be a bool, not int"):
        kc.foot_force(gv, np.ones(4), np.zeros(3), np.zeros(3), np.zeros(3), 1, f, vs)


def test_tree_coordinates_as_lists_give_the_bits_of_arrays():
    args = packed_args()
    args[0][6:] += np.linspace(-0.3, 0.3, 12)
    args[1][:] = np.linspace(-1.0, 1.0, 18)
    kc.packed_forces(*args)
    from_arrays = args[6].copy()
    args[6][:] = np.nan
    kc.packed_forces(args[0].tolist(), args[1].tolist(), *args[2:])
    assert args[6].tobytes() == from_arrays.tobytes()


def ground(**kw) -> np.ndarray:
    return gr.ground_vector(params.replace(MECH, {f"ground.{k}": v for k, v in kw.items()}).ground)


BUMPS = {"terrain": "heightmap", "heightmap_file": "terrain/bumps.csv",
         "heightmap_origin": [-1.0, -1.0], "heightmap_spacing": 0.1}


@pytest.mark.parametrize("index, value, words", [
    (gr.G_TERRAIN, 4.0, "unknown terrain code"),
    (gr.G_TERRAIN, 0.5, "unknown terrain code"),
    (gr.G_LAW, 2.0, "unknown contact law code"),
    (gr.G_MU, -0.1, "mu is not >= 0"),
    (gr.G_MU, math.nan, "mu is not >= 0"),
    (gr.G_NSTEPS, 9.0, "step count"),
    (gr.G_NSTEPS, 1.5, "step count"),
    (gr.G_HM, 1.0, "height map sizes"),
    (gr.G_HM + 1, 1e9, "height map sizes"),
    (gr.G_HM + 4, 0.0, "height map sizes"),
])
def test_a_bad_packed_ground_is_refused(index, value, words):
    gv = ground(**BUMPS)
    kc.terrain(gv, 0.3, 0.2)
    gv[index] = value
    with pytest.raises(ValueError, match=f"terrain\\(\\): argument 'gv': .*{words}"):
        kc.terrain(gv, 0.3, 0.2)


def test_a_height_map_longer_than_its_vector_is_refused():
    gv = ground(**BUMPS)
    with pytest.raises(ValueError, match="longer than the packed ground"):
        kc.terrain(gv[:-1].copy(), 0.3, 0.2)


def test_a_nan_position_on_a_height_map_reads_no_cell():
    h, nx, ny, nz = kc.terrain(ground(**BUMPS), math.nan, 0.2)
    assert all(math.isnan(v) for v in (h, nx, ny, nz))


def test_touchdown_point_between_two_points_at_one_height_raises_as_numba_did():
    gv = ground()
    with pytest.raises(ZeroDivisionError, match="touchdown_point"):
        kc.touchdown_point(gv, np.array([0.0, 0.0, 0.01]), np.array([0.1, 0.0, 0.01]),
                           np.zeros(3))


def test_leg2d_columns_are_checked():
    from quadcosim.plant.leg2d import contact as k2

    geom, pos = np.array([0.1, 0.2, 0.2]), np.zeros(2)
    k2.foot_jacobian(np.zeros(5), geom, 2, pos, np.zeros((2, 5)))
    with pytest.raises(ValueError, match="'pitch_col': pitch column"):
        k2.foot_jacobian(np.zeros(5), geom, 3, pos, np.zeros((2, 5)))
    with pytest.raises(ValueError, match="'qt': too few tree coordinates"):
        k2.foot_jacobian(np.zeros(3), geom, -1, pos, np.zeros((2, 3)))
    with pytest.raises(ValueError, match="'jac' must have 10 elements, not 8"):
        k2.foot_jacobian(np.zeros(5), geom, 2, pos, np.zeros((2, 4)))


# ------------------------------------------------------------------------------ the build
STRICT = ["-std=c99", "-O2", "-ffp-contract=off", "-fno-fast-math", "-Wall", "-Wextra",
          "-Werror", "-pedantic", "-Wconversion", "-Wshadow", "-Wstrict-prototypes"]


@pytest.mark.skipif(shutil.which("gcc") is None, reason="no gcc")
def test_the_kernels_compile_without_a_warning_and_need_only_libm(tmp_path):
    """The kernels alone (not the CPython module) under stricter flags than setup.py's, linked
    into a shared object with libm only and nothing undefined beyond libc and libm."""
    sources = sorted(p for p in C_DIR.glob("*.c") if p.name != "_kernels.c")
    lib = tmp_path / "libkernels.so"
    proc = subprocess.run(["gcc", *STRICT, "-fPIC", "-shared", "-Wl,--no-undefined", "-o",
                           str(lib), *map(str, sources), "-lm"], capture_output=True, text=True)
    assert proc.returncode == 0 and not proc.stderr, proc.stderr
    proc = subprocess.run(["gcc", *STRICT[:-3], "-fsyntax-only",
                           f"-I{sysconfig.get_paths()['include']}", str(C_DIR / "_kernels.c")],
                          capture_output=True, text=True)
    assert proc.returncode == 0 and not proc.stderr, proc.stderr


def test_the_module_is_the_one_built_in_place_from_these_sources():
    assert Path(kernels.__file__) == C_DIR / f"_kernels{EXT_SUFFIX}"
    from quadcosim.plant.c.source_digest import source_digest

    assert kernels.SOURCE_DIGEST == source_digest(C_DIR)


def test_a_module_built_from_other_sources_is_refused(tmp_path):
    shutil.copytree(ROOT / "plant", tmp_path / "plant",
                    ignore=shutil.ignore_patterns("__pycache__"))
    with (tmp_path / "plant" / "c" / "terrain.c").open("a") as f:
        f.write("/* changed after the build */\n")
    proc = subprocess.run([sys.executable, "-c", "import plant.c"], cwd=tmp_path,
                          capture_output=True, text=True)
    assert proc.returncode != 0
    assert "was built from other sources" in proc.stderr and "rebuild it" in proc.stderr


def test_the_plants_step_without_numba_or_llvmlite():
    code = """
import sys
from quadcosim.plant.leg2d.model import Leg2DPlant
from quadcosim.plant.leg2d.params import load_leg2d
from quadcosim.plant.quadruped.model import QuadrupedPlant
from quadcosim.plant.quadruped.params import load_mech
for plant in (QuadrupedPlant(load_mech()), Leg2DPlant(load_leg2d())):
    for _ in range(5):
        plant.step(1e-3)
print(sorted(m for m in sys.modules if m.split('.')[0] in ('numba', 'llvmlite')))
"""
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"


def test_the_plant_fmus_ship_the_extension_and_no_numba(plant_fmu):
    from quadcosim.cosim.export.builder import FMU_SPECS, build_fmu
    from quadcosim.cosim.export.runtime import clean_elf

    # the package's build as an FMU ships it: debug information (which names this machine's
    # folders) taken out, nothing else changed
    built = clean_elf(C_DIR / f"_kernels{EXT_SUFFIX}")
    for fmu in (plant_fmu, build_fmu(FMU_SPECS["leg2d"])):
        with zipfile.ZipFile(fmu) as z:
            names = z.namelist()
            package = z.read("resources/slavemodule.txt").decode().partition(".")[0]
            assert z.read(f"resources/{package}/plant/c/_kernels{EXT_SUFFIX}") == built
            assert not [n for n in names if "numba" in n or n.endswith("plant/kernels.py")]
            assert not [n for n in names if n.endswith((".nbi", ".nbc"))]
