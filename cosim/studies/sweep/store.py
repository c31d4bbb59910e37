"""The results table of a sweep: ``results.jsonl``, one JSON record per evaluation, appended
as it finishes.

Records are keyed by the parameter values (rounded, :func:`point_key`) and carry the sweep's
signature (:meth:`~cosim.config.sweep.SweepSpec.signature`: everything else that changes the
result); a rerun of the same sweep skips every key already in the table with that signature,
so an interrupted sweep resumes where it stopped.
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from quadcosim.cosim.config.sweep import round_value

log = logging.getLogger(__name__)

RESULTS_FILE = "results.jsonl"
#: record statuses that count as finished (an error is evaluated again on resume)
FINISHED = ("ok", "infeasible")


def point_key(params: Mapping[str, float]) -> str:
    """The key of a point: its rounded parameter values as sorted JSON."""
    return json.dumps({k: round_value(v) for k, v in sorted(params.items())})


def read_results(path: Path, signature: str) -> dict[str, dict[str, Any]]:
    """Finished records of ``path`` with ``signature``, by key (errors are not finished)."""
    done: dict[str, dict[str, Any]] = {}
    if not path.exists():
        return done
    other = 0
    with open(path, encoding="utf-8") as f:
        for i, line in enumerate(f, 1):
            line = line.strip()
            if not line:
                continue
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                log.warning("%s:%d: not JSON (an interrupted write?), ignored", path, i)
                continue
            if rec.get("signature") != signature:
                other += 1
            elif rec.get("status") in FINISHED:
                done[rec["key"]] = rec
    if other:
        log.warning("%s: %d record(s) of another sweep set-up (signature) are ignored", path,
                    other)
    return done


def end_line(path: Path) -> None:
    """Terminate a last line cut off by an interruption, so that appends start a new line."""
    if path.exists() and path.stat().st_size:
        with open(path, "rb+") as f:
            f.seek(-1, os.SEEK_END)
            if f.read(1) != b"\n":
                f.write(b"\n")
