"""Helpers shared by the benchmarks: timing statistics, JSON output, the RESULT line.

Every benchmark writes its JSON to a scratch folder (``$TMPDIR/palop-benchmarks``) unless it is run
with ``--save``, which writes to ``benchmarks/results/`` (the shipped figures docs/benchmarks.md
cites): a quick run never overwrites them. ``--save`` is taken off the command line here, before
the script reads its own options.
"""

from __future__ import annotations

import json
import platform
import statistics
import sys
import tempfile
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"
SAVE = "--save" in sys.argv
if SAVE:
    sys.argv.remove("--save")


def stats_ms(seconds: list[float]) -> dict:
    ms = [s * 1000 for s in seconds]
    return {"median_ms": statistics.median(ms), "min_ms": min(ms), "max_ms": max(ms), "n": len(ms)}


def machine() -> dict:
    import os

    return {"python": sys.version.split()[0], "platform": platform.platform(), "cpus": os.cpu_count()}


def write_json(path: Path, data: dict) -> None:
    """Write a benchmark's result: to ``path`` with ``--save`` or when it is outside
    benchmarks/results/, else to the scratch folder under the same name."""
    path = Path(path)
    if not SAVE and (path.resolve().parent == RESULTS or RESULTS in path.resolve().parents):
        path = Path(tempfile.gettempdir()) / "palop-benchmarks" / path.resolve().relative_to(RESULTS)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2, sort_keys=True))
    print(f"wrote {path}")


def result_line(**kv) -> str:
    return "RESULT " + " ".join(f"{k}={v:.2f}" if isinstance(v, float) else f"{k}={v}" for k, v in kv.items())
