"""A shipped cells file with an experiment's complete scenes merged in.

    python scripts/merge_cells.py FOLDER CELLS_A_SCENE SHIPPED.csv.gz [CELLS.csv]

FOLDER is an experiment's runs folder; a scene of it is complete when CELLS_A_SCENE of its cells
have finished (``SCENE/VARIANT-SEED/done.json``). SHIPPED (gzip-compressed CSV, written again, or
made when missing) keeps every row of a scene that is not complete in FOLDER and takes the complete
scenes' rows from CELLS (default ``FOLDER/cells.csv``, which ``palop experiment summary FOLDER``
writes; a ``.gz`` is read as such). Rows are grouped by scene (the first column), in the order each
file has them within a scene. Prints the complete scenes, comma-separated. The shipped files are the
record: runs spread over machines, whose runs folders do not travel, add up a scene at a time.
"""

from __future__ import annotations

import csv
import gzip
import io
import sys
from pathlib import Path


def complete_scenes(folder: Path, per_scene: int) -> set[str]:
    """The scenes of an experiment folder with at least ``per_scene`` finished cells."""
    if not folder.is_dir():
        return set()
    return {s.name for s in folder.iterdir() if s.is_dir() and len(list(s.glob("*/done.json"))) >= per_scene}


def _rows(path: Path) -> tuple[list[str], list[list[str]]]:
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rt", newline="") as fh:
        r = csv.reader(fh)
        return next(r), list(r)


def merge(folder: Path, per_scene: int, shipped: Path, cells: Path | None = None) -> list[str]:
    """Write ``shipped`` with ``folder``'s complete scenes in place of theirs; returns those scenes.
    Raises ValueError when the two files' columns differ (nothing is written then)."""
    complete = complete_scenes(folder, per_scene)
    header: list[str] | None = None
    by_scene: dict[str, list[list[str]]] = {}
    if shipped.exists():
        header, rows = _rows(shipped)
        for row in rows:
            if row[0] not in complete:
                by_scene.setdefault(row[0], []).append(row)
    if complete:
        src = cells or folder / "cells.csv"
        h, rows = _rows(src)
        if header is not None and h != header:
            raise ValueError(f"{src}: its columns {h} are not those of {shipped} ({header})")
        header = h
        for row in rows:
            if row[0] in complete:
                by_scene.setdefault(row[0], []).append(row)
    if header is not None:
        buf = io.StringIO(newline="")
        w = csv.writer(buf)
        w.writerow(header)
        for scene in sorted(by_scene):
            w.writerows(by_scene[scene])
        shipped.parent.mkdir(parents=True, exist_ok=True)
        shipped.write_bytes(gzip.compress(buf.getvalue().encode(), 9, mtime=0))
    return sorted(complete)


def main(argv: list[str] | None = None) -> int:
    """The command line: prints the complete scenes; a column mismatch is exit 2."""
    a = sys.argv[1:] if argv is None else argv
    if len(a) not in (3, 4):
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    try:
        got = merge(Path(a[0]), int(a[1]), Path(a[2]), Path(a[3]) if len(a) == 4 else None)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(",".join(got))
    return 0


if __name__ == "__main__":
    sys.exit(main())
