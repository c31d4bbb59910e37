"""How far each platform's libm is from x86-64 glibc's on the functions our C laws call
(``tests/fmus/hosts/libm_probe.c``: sin cos atan atan2 acos pow sqrt floor fmod, and hypot).

StandPD calls none of them on the path of a value, so its FMUs are bit-identical everywhere
(test_cross_standpd.py); the Raibert law calls sin, cos, atan2, ... and will be as identical as
these functions are. Measured on 20 000 inputs (|x| <= 7 and up to 1e4), and asserted here on
3 000 of the same kinds:

* aarch64 glibc (same release, 2.36): sin cos atan atan2 acos pow sqrt floor fmod identical;
  hypot differs by 1 ulp in ~13 % of the inputs (glibc's hypot takes an FMA path on aarch64).
* mingw-w64 (its own libm is linked into the DLL; nothing mathematical comes from msvcrt):
  sqrt, floor and fmod identical (correctly rounded or exact); atan, atan2, acos, pow, hypot
  within 1 ulp; sin and cos within 1 ulp for |x| <= 7 (~0.1 % of the inputs differ) and, for
  large |x|, within 2^-53 absolute (near their zeros that is up to a few hundred ulp: its
  argument reduction is not glibc's).
"""

from __future__ import annotations

import numpy as np
import pytest
from cross_tools import HOSTS, NATIVE, decode_f64, f64, need_target, ulp_distance

FUNCTIONS = ("sin", "cos", "atan", "atan2", "acos", "pow", "sqrt", "floor", "fmod", "hypot")
N = 3000
#: per target: function -> largest ulp distance from x86-64 glibc (0: identical)
ULP_BOUNDS = {
    "aarch64-linux": {**dict.fromkeys(FUNCTIONS, 0), "hypot": 1},
    "x86_64-windows": {**dict.fromkeys(("sqrt", "floor", "fmod"), 0),
                       **dict.fromkeys(("atan", "atan2", "acos", "pow", "hypot"), 1)},
}
SMALL = 7.0  # |x| up to ~2 pi: the angles of the laws


def inputs() -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.uniform(-SMALL, SMALL, N // 2), rng.uniform(-1.2, 1.2, N // 4),
                        rng.uniform(-1e4, 1e4, N - N // 2 - N // 4)])
    y = np.concatenate([rng.uniform(-SMALL, SMALL, N // 2), rng.uniform(0.01, 10, N // 4),
                        rng.uniform(-50, 50, N - N // 2 - N // 4)])
    return x, y


@pytest.fixture(scope="module")
def probe(runner, tmp_path_factory):
    """``probe(target) -> array (N, len(FUNCTIONS))`` of that platform's libm (run once)."""
    root = tmp_path_factory.mktemp("libm")
    x, y = inputs()
    data = root / "in.txt"
    data.write_text("".join(f"{f64(a)} {f64(b)}\n" for a, b in zip(x, y, strict=True)))
    done: dict[str, np.ndarray] = {}

    def get(name: str) -> np.ndarray:
        if name not in done:
            t = need_target(name)
            exe = t.compile([HOSTS / "libm_probe.c", HOSTS / "host_common.c"], [HOSTS], {},
                            root / f"libm_probe-{name}{t.exe_suffix}", kind="program",
                            extra_flags=["-Wall", "-Wextra", "-Werror",
                                         *(["-municode"] if t.windows else [])])
            out = root / f"{name}.out"
            p = runner.run(t, exe, [data, out], paths=(0, 1))
            assert p.returncode == 0, p.stderr
            done[name] = np.array([[decode_f64(v) for v in line.split()]
                                   for line in out.read_text().splitlines()])
        return done[name]

    return get


@pytest.mark.parametrize("target", sorted(ULP_BOUNDS))
def test_libm_distance_from_x86_64_glibc(probe, target):
    ref, got = probe(NATIVE), probe(target)
    x, _ = inputs()
    assert ref.shape == got.shape == (N, len(FUNCTIONS))
    summary = {}
    for k, fn in enumerate(FUNCTIONS):
        d = np.array([ulp_distance(a, b) for a, b in zip(ref[:, k], got[:, k], strict=True)])
        summary[fn] = (int((d > 0).sum()), int(d.max()))
        bound = ULP_BOUNDS[target].get(fn)
        if bound is not None:
            assert d.max() <= bound, (fn, summary[fn])
        else:  # mingw-w64's sin and cos
            small = np.abs(x) <= SMALL
            assert d[small].max() <= 1, (fn, int(d[small].max()))
            assert np.abs(ref[:, k] - got[:, k]).max() <= 2.0**-53, fn
    print(f"\n{target} vs {NATIVE} (inputs differing, max ulp): {summary}")
    if target == "aarch64-linux":
        assert summary["hypot"][0] > 0  # the bound is not vacuous: the FMA path shows
    else:
        assert summary["sin"][0] > 0 and summary["sqrt"] == (0, 0)
