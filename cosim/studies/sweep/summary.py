"""How a sweep went (:class:`SweepSummary`) and the text ``quadcosim sweep`` prints."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from quadcosim.cosim.config.sweep import SweepSpec


@dataclass
class SweepSummary:
    """How a sweep went: counts, the best feasible record, timing."""

    results: Path
    evaluated: int = 0
    skipped: int = 0
    infeasible: int = 0
    errors: int = 0
    best: dict[str, Any] | None = None
    wall_time: float = 0.0
    workers: int = 0
    records: list[dict[str, Any]] = field(default_factory=list)

    @property
    def throughput(self) -> float:
        """Evaluations per minute of wall time (this session's)."""
        return 60.0 * self.evaluated / self.wall_time if self.wall_time > 0 else 0.0

    def to_dict(self) -> dict[str, Any]:
        return {"results": str(self.results), "evaluated": self.evaluated,
                "skipped": self.skipped, "infeasible": self.infeasible, "errors": self.errors,
                "best": self.best, "wall_time": self.wall_time, "workers": self.workers,
                "evaluations_per_minute": self.throughput}


def better(rec: dict[str, Any], best: dict[str, Any] | None) -> bool:
    """Whether ``rec`` is feasible with a finite objective below ``best``'s."""
    v = rec.get("objective")
    if rec.get("status") != "ok" or v is None or not math.isfinite(v):
        return False
    return best is None or v < best["objective"]


def format_summary(spec: SweepSpec, summary: SweepSummary) -> str:
    """The text ``quadcosim sweep`` prints."""
    lines = [f"sweep {spec.name} ({spec.method}, objective {spec.objective}): "
             f"{summary.evaluated} evaluated, {summary.skipped} already in the table, "
             f"{summary.infeasible} infeasible, {summary.errors} errors",
             f"workers: {summary.workers}, wall time {summary.wall_time:.1f} s, "
             f"{summary.throughput:.2f} evaluations per minute",
             f"results: {summary.results}"]
    b = summary.best
    if b:
        lines.append("best: " + ", ".join(f"{k} = {v:g}" for k, v in b["params"].items())
                     + f" -> {spec.objective} = {b['objective']:.4f}")
        others = {k: v for k, v in b["metrics"].items() if k != spec.objective}
        if others:
            lines.append("      " + ", ".join(f"{k} = {v:.4f}" for k, v in others.items()))
    else:
        lines.append("best: no feasible point")
    return "\n".join(lines)
