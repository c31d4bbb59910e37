"""``results.csv`` text: the block writer's shortcuts give exactly the plain formatting."""

from __future__ import annotations

import numpy as np
import pytest
from quadcosim.cosim.results.run_folder import DIGITS, CsvRecorder


def _plain(rows: list[list[float]], specs: list[str]) -> str:
    return "".join(",".join(spec % v for spec, v in zip(specs, r, strict=True)) + "\n"
                   for r in rows)


@pytest.mark.parametrize("order", [1, -1], ids=["sources-in-order", "sources-reversed"])
def test_block_writer_text_equals_plain_formatting(tmp_path, order):
    rng = np.random.default_rng(7)
    real = np.zeros(5)
    flags = np.zeros(3, dtype=np.int32)
    free = np.array([0.3, -0.0, 1e-17])  # constant for a while, then changed
    sources = [(0, 5, real), (5, 8, flags), (8, 11, free)][::order]
    rec = CsvRecorder(tmp_path / "r.csv", [f"c{i}" for i in range(11)], sources,
                      flush_rows=64)
    assert rec._tiled is not None  # one concatenate per row
    expected = []
    for k in range(300):
        real[:] = rng.standard_normal(5) * 10.0 ** rng.integers(-8, 8)
        if k % 17 == 0:
            real[2] = np.nan
        flags[:] = rng.integers(0, 2, 3)
        if k == 150:
            free[1] = 0.0  # sign of zero changes: must show in the text
        if k == 200:
            free[0] = 2.5
        t = k * 1e-3
        rec.record(t)
        expected.append([t, *real.tolist(), *flags.tolist(), *free.tolist()])
    rec.close()
    specs = ["%r"] + [f"%.{DIGITS}g"] * 5 + ["%d"] * 3 + [f"%.{DIGITS}g"] * 3
    lines = (tmp_path / "r.csv").read_text().splitlines(keepends=True)
    assert lines[0] == ",".join(f'"{c}"' for c in ["time", *[f"c{i}" for i in range(11)]]) + "\n"
    assert "".join(lines[1:]) == _plain(expected, specs)
    assert rec.rows == 300
    assert ",-0," in lines[1] and ",-0," not in lines[151 + 1]


def test_sources_that_do_not_tile_the_row_are_copied_one_by_one(tmp_path):
    a, b = np.array([1.5, 2.5]), np.array([7.0])
    rec = CsvRecorder(tmp_path / "r.csv", ["a0", "a1", "gap", "b"], [(0, 2, a), (3, 4, b)])
    assert rec._tiled is None
    rec.record(0.0)
    rec.close()
    assert (tmp_path / "r.csv").read_text().splitlines()[1] == "0.0,1.5,2.5,0,7"
