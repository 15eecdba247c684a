"""Small recorded frames of a run, for the run viewer (``palop view``).

Every ``every``-th operation the agent's frame is shrunk to ``size`` pixels wide and stored as JPEG in
``frames.sqlite`` with what the agent made of it: its pose, the low-level action and its outcome, the
detections (box scaled to the small frame, type, score) and the anchor each joined (constant,
position). Rows are keyed by iteration, so a resumed run that replays operations after its last
checkpoint writes the same rows again; they are committed with every checkpoint.
"""

from __future__ import annotations

import io
import json
import sqlite3
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["FrameRecorder", "read_frames"]

_SCHEMA = """
CREATE TABLE IF NOT EXISTS frames (
    iteration INTEGER PRIMARY KEY, segment INTEGER NOT NULL, width INTEGER NOT NULL, height INTEGER NOT NULL,
    jpeg BLOB NOT NULL, meta TEXT NOT NULL
);
"""


class FrameRecorder:
    """Writes small JPEG frames and their detections to a SQLite file."""

    def __init__(self, path: Path, every: int = 1, size: int = 128, quality: int = 70, segment: int = 0) -> None:
        self.path, self.every, self.size, self.quality, self.segment = Path(path), every, size, quality, segment
        if self.path.is_symlink():
            from ..errors import ConfigError

            raise ConfigError(f"{self.path} is a symbolic link; palop does not write through links (remove it)")
        self.db = sqlite3.connect(self.path)
        # WAL with normal sync: a commit survives the process being killed; frames are a diagnostic,
        # so a power cut may cost the last ones (the dataset itself syncs fully)
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.execute("PRAGMA synchronous=NORMAL")
        self.db.executescript(_SCHEMA)
        self.bytes = 0
        self.count = 0

    def record(self, iteration: int, obs: Any, sightings: list, detections: list) -> None:
        """Store the frame of ``iteration`` if it is one to keep."""
        if self.every <= 0 or iteration % self.every:
            return
        from PIL import Image

        h, w = obs.rgb.shape[:2]
        sw = min(self.size, w)
        sh = max(1, round(h * sw / w))
        im = Image.fromarray(np.asarray(obs.rgb, np.uint8)).resize((sw, sh), Image.Resampling.BILINEAR)
        buf = io.BytesIO()
        im.save(buf, "JPEG", quality=self.quality)
        s = sw / w
        joined = {id(x.detection): x for x in sightings}
        dets = []
        for d in detections:
            x = joined.get(id(d))
            dets.append(
                {
                    "box": [round(v * s, 1) for v in d.box],
                    "type": d.type,
                    "score": round(float(d.score), 3),
                    "const": x.anchor.name if x is not None else None,
                    "at": [round(float(v), 2) for v in x.anchor.position[:2]] if x is not None else None,
                }
            )
        meta = {
            "pose": [round(float(v), 3) for v in obs.pose],
            "action": str(obs.action),
            "ok": bool(obs.success),
            "error": obs.error or "",
            "dets": dets,
        }
        blob = buf.getvalue()
        self.db.execute(
            "INSERT OR REPLACE INTO frames VALUES (?, ?, ?, ?, ?, ?)",
            (iteration, self.segment, sw, sh, blob, json.dumps(meta, separators=(",", ":"))),
        )
        self.bytes += len(blob)
        self.count += 1

    def flush(self) -> None:
        """Commit what was recorded (with every checkpoint and at the end)."""
        self.db.commit()

    def close(self) -> None:
        """Commit and close; safe to call twice."""
        if self.db is not None:
            self.db.commit()
            self.db.close()
            self.db = None  # type: ignore[assignment]


def read_frames(path: Path, limit: int | None = None) -> list[dict]:
    """The recorded frames, by iteration: iteration, segment, width, height, jpeg (bytes), meta (dict).

    ``limit`` keeps at most that many, evenly spread over the run."""
    path = Path(path)
    if not path.exists():
        return []
    db = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    try:
        return _read_frames(db, limit)
    except (sqlite3.Error, ValueError, TypeError) as e:
        from ..errors import ConfigError

        raise ConfigError(f"{path}: not a readable frame index ({type(e).__name__}: {e})") from None
    finally:
        db.close()


def _read_frames(db, limit: int | None) -> list[dict]:
    its = [r[0] for r in db.execute("SELECT iteration FROM frames ORDER BY iteration")]
    if limit is not None and len(its) > limit:
        keep = {its[int(i * (len(its) - 1) / max(limit - 1, 1))] for i in range(limit)}
    else:
        keep = set(its)
    out = []
    for it, seg, w, h, jpeg, meta in db.execute(
        "SELECT iteration, segment, width, height, jpeg, meta FROM frames ORDER BY iteration"
    ):
        if it in keep:
            out.append(
                {"iteration": it, "segment": seg, "width": w, "height": h, "jpeg": jpeg, "meta": json.loads(meta)}
            )
    return out
