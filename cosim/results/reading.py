"""Run folders read back: :func:`read_run` (results.csv or results.npy with the summary),
:func:`read_strings` (strings.csv), :class:`RunData`. The files are written by
:mod:`cosim.results.run_folder`, whose docstring describes them."""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from quadcosim.cosim.results.run_folder import (
    NPY_FILE,
    RESULTS_FILE,
    STRINGS_FILE,
    SUMMARY_FILE,
)


@dataclass
class RunData:
    """A finished (or partial) run read back from its folder.

    Attributes
    ----------
    path : Path
        The run folder.
    results : numpy structured array
        The results (field ``time`` first): ``results.npy`` as ``numpy.load`` reads it, or
        ``results.csv`` as ``fmpy.util.read_csv`` reads it (float64 fields), its integer
        columns (those the summary's ``columns`` table gives a ``dtype``) read exactly into
        int64 and uint64 fields, as in results.npy.
    summary : dict
        ``summary.json`` (empty if missing).
    """

    path: Path
    results: np.ndarray
    summary: dict[str, Any]

    @property
    def results_path(self) -> Path:
        """The run's results file (``results.csv`` or ``results.npy``)."""
        return results_file(self.path)

    @property
    def label(self) -> str:
        s = self.summary
        return s.get("label") or s.get("scenario") or self.path.name

    def has(self, name: str) -> bool:
        return name in (self.results.dtype.names or ())

    def column(self, name: str) -> np.ndarray:
        """A column by FMI variable name (also ``unit.name``)."""
        return self.results[name]


def read_strings(path: str | Path) -> dict[str, list]:
    """``strings.csv`` of a run folder as columns: ``{"time": [floats], name: [str]}``
    (empty if the run recorded no String or Binary variable; a Binary column holds hex
    text, ``bytes.fromhex`` gives its bytes)."""
    path = Path(path)
    file = path if path.is_file() else path / STRINGS_FILE
    if not file.is_file():
        return {}
    with open(file, encoding="utf-8", newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    out: dict[str, list] = {name: [r[k] for r in body] for k, name in enumerate(header)}
    out["time"] = [float(x) for x in out["time"]]
    return out


def results_file(folder: str | Path) -> Path:
    """The results file of a run folder: ``results.csv``, else ``results.npy`` (the csv
    path when there is neither)."""
    folder = Path(folder)
    for name in (RESULTS_FILE, NPY_FILE):
        if (folder / name).is_file():
            return folder / name
    return folder / RESULTS_FILE


def read_run(path: str | Path) -> RunData:
    """Read a run folder (or its ``results.csv`` / ``results.npy``).

    Raises
    ------
    FileNotFoundError
        No results file.
    ValueError
        An empty or unreadable results file.
    """
    path = Path(path)
    folder = path.parent if path.is_file() else path
    file = path if path.is_file() else results_file(folder)
    if not file.is_file():
        raise FileNotFoundError(f"{folder}: no {RESULTS_FILE} or {NPY_FILE} (is it a run "
                                f"folder?)")
    if file.suffix == ".npy":
        try:
            results = np.load(file)
        except Exception as exc:
            raise ValueError(f"{file}: not a readable results file: {exc}") from None
        if results.dtype.names is None or results.shape[0] < 1:
            raise ValueError(f"{file}: no data rows")
    else:
        from fmpy.util import read_csv

        with open(file, encoding="utf-8") as f:
            lines = sum(1 for _ in f)
        if lines < 2:
            raise ValueError(f"{file}: no data rows")
        try:
            results = read_csv(str(file))
        except Exception as exc:
            raise ValueError(f"{file}: not a readable results file: {exc}") from None
    summary_path = folder / SUMMARY_FILE
    summary = json.loads(summary_path.read_text()) if summary_path.is_file() else {}
    if file.suffix != ".npy":
        exact = {c["column"]: c["dtype"] for c in summary.get("columns") or ()
                 if c.get("file") == "results" and c.get("dtype") in ("int64", "uint64")}
        if exact:
            results = _exact_integers(file, results, exact)
    return RunData(folder, results, summary)


def _exact_integers(file: Path, results: np.ndarray, exact: dict[str, str]) -> np.ndarray:
    """``results`` (as ``fmpy.util.read_csv`` read ``file``) with the columns ``exact``
    (name -> ``int64``/``uint64``) read again from the text, every digit (a field that is
    no integer leaves its column as read)."""
    with open(file, encoding="utf-8") as f:
        header = [h.strip() for h in next(csv.reader([f.readline()]))]
        picked = [(k, nm) for k, nm in enumerate(header) if nm in exact]
        if not picked:
            return results
        columns: dict[str, list[int]] = {nm: [] for _, nm in picked}
        try:
            for line in f:
                fields = line.rstrip("\n").split(",")
                for k, nm in picked:
                    columns[nm].append(int(fields[k]))
        except (ValueError, IndexError):
            return results
    names = results.dtype.names or ()
    dtype = [(nm, exact[nm] if nm in columns else results.dtype[nm]) for nm in names]
    out = np.empty(results.shape, dtype=dtype)
    for nm in names:
        out[nm] = np.array(columns[nm], dtype=exact[nm]) if nm in columns else results[nm]
    return out
