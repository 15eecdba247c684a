"""Datasets on disk: each crop a PNG, each sample a row in a SQLite index.

Crash safety: a crop is written to a temporary file and renamed into place before its row is
committed (SQLite in WAL mode). A sample is *saved* once :meth:`Dataset.add` returns; a process
killed at any moment loses no saved sample, and leaves at most a PNG without a row, which
:meth:`Dataset.open` removes. Rows and crops reach the disk itself at :meth:`Dataset.sync` (the
agent calls it with each checkpoint; ``synchronous=NORMAL`` between): a power cut, unlike a kill,
may lose what came after the last sync, which a resumed run takes again from its checkpoint. A run resumes by opening its dataset
again; the sample key (run, segment, step, constant, property) is unique, so nothing is stored twice.

A crop read back by the process that wrote it (its features at the next Train action, G's crops at
the evaluation) comes from the pixels kept in memory while its file is unchanged
(:meth:`Dataset.read_crop`, :data:`KEPT_BYTES`), the same pixels as the PNG.
"""

from __future__ import annotations

import hashlib
import io
import os
import shutil
import sqlite3
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..rundir import RunDir

__all__ = ["Dataset", "Sample", "SCHEMA", "forget_crops"]

#: the pixels of the crops this process wrote last, by file, at most KEPT_BYTES of them: a crop read
#: soon after it was written (its features at the next Train action, G's crops at the evaluation)
#: comes from here instead of a PNG decode, with the same pixels (PNG is lossless). An entry serves
#: only while its file is the one written (the same inode, size and modification time).
KEPT_BYTES = 64 << 20
_KEPT: OrderedDict[str, tuple[np.ndarray, tuple[int, int, int]]] = OrderedDict()
_KEPT_SIZE = [0]
_KEPT_LOCK = threading.Lock()


def _stamp(st: os.stat_result) -> tuple[int, int, int]:
    return st.st_ino, st.st_size, st.st_mtime_ns


def _keep(path: str, pixels: np.ndarray) -> None:
    """Keep the pixels of the crop just written at ``path`` (a copy), the oldest going past KEPT_BYTES."""
    try:
        stamp = _stamp(os.stat(path))
    except OSError:
        return
    a = np.array(pixels, copy=True)
    with _KEPT_LOCK:
        old = _KEPT.pop(path, None)
        if old is not None:
            _KEPT_SIZE[0] -= old[0].nbytes
        _KEPT[path] = (a, stamp)
        _KEPT_SIZE[0] += a.nbytes
        while _KEPT_SIZE[0] > KEPT_BYTES and _KEPT:
            _KEPT_SIZE[0] -= _KEPT.popitem(last=False)[1][0].nbytes


def _kept(path: str) -> np.ndarray | None:
    """A copy of the kept pixels of the crop at ``path`` while the file is still the one written."""
    hit = _KEPT.get(path)
    if hit is None:
        return None
    try:
        same = _stamp(os.stat(path)) == hit[1]
    except OSError:
        same = False
    if not same:
        forget_crops(path)
        return None
    return hit[0].copy()


def forget_crops(root: Path | str | None = None) -> int:
    """Drop the kept pixels of crops at or under ``root`` (every one when None); returns how many went."""
    with _KEPT_LOCK:
        if root is None:
            gone = list(_KEPT)
        else:
            r = str(root)
            gone = [k for k in _KEPT if k == r or k.startswith(r.rstrip(os.sep) + os.sep)]
        for k in gone:
            _KEPT_SIZE[0] -= _KEPT.pop(k)[0].nbytes
    return len(gone)


SCHEMA = """
CREATE TABLE IF NOT EXISTS samples (
    id INTEGER PRIMARY KEY,
    run TEXT NOT NULL, scene TEXT NOT NULL, segment INTEGER NOT NULL, step INTEGER NOT NULL,
    const TEXT NOT NULL, type TEXT NOT NULL, prop TEXT NOT NULL, value TEXT NOT NULL, positive INTEGER NOT NULL,
    x0 INTEGER, y0 INTEGER, x1 INTEGER, y1 INTEGER,
    pose_x REAL, pose_y REAL, pose_yaw REAL, pose_horizon REAL,
    detector TEXT NOT NULL, source TEXT NOT NULL, file TEXT NOT NULL,
    truth INTEGER,            -- audit only: the simulator's value at that moment (NULL when unknown)
    created REAL NOT NULL,
    UNIQUE (run, segment, step, const, prop)
);
CREATE INDEX IF NOT EXISTS samples_pair ON samples (type, prop, positive);
"""


@dataclass
class Sample:
    """One labelled crop of T[t,p] (or of G): where it came from, its label, the audited truth."""

    id: int
    run: str
    scene: str
    segment: int
    step: int
    const: str
    type: str
    prop: str
    value: str
    positive: bool
    box: tuple[int, int, int, int]
    pose: tuple[float, float, float, float]
    detector: str
    source: str
    file: str
    truth: bool | None


def _write_png(path: Path, rgb: np.ndarray) -> None:
    from PIL import Image

    from ..safeio import atomic_write

    # renamed into place whole (a kill never leaves half a crop), not synced one by one: a power cut
    # may lose the newest crops, which training skips and counts (readable_crops); the index syncs
    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, format="PNG")
    atomic_write(path, buf.getbuffer(), sync=False)


def _link_crop(src: Path, path: Path) -> bool:
    """``path`` made a hard link of the crop ``src`` (the same pixels, stored once), renamed into place
    whole like a written one; False where the file system has no hard links (the crop is written)."""
    import secrets

    from ..safeio import _check_target

    _check_target(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")  # what repair() removes
    try:
        os.link(src, tmp)
    except OSError:
        return False
    try:
        os.replace(tmp, path)
    except OSError:
        tmp.unlink(missing_ok=True)
        return False
    return True


class Dataset:
    """``T[t,p]`` of one run directory: ``DIR/dataset.sqlite`` and ``DIR/images/TYPE/*.png``."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.images = self.root / "images"
        self.images.mkdir(parents=True, exist_ok=True)
        for p in (self.root / RunDir.DATASET, self.images):
            if p.is_symlink():
                raise ConfigError(f"{p} is a symbolic link; palop does not write through links (remove it)")
        if not (self.root / RunDir.DATASET).exists():  # a dataset made anew: features of earlier crops go
            from .classifiers import forget_features

            forget_features(self.root)
            forget_crops(self.root)
        self.db = sqlite3.connect(self.root / RunDir.DATASET, isolation_level=None)
        try:
            self.db.execute("PRAGMA journal_mode=WAL")
            self.db.execute("PRAGMA synchronous=NORMAL")  # a commit survives a kill; sync() for a power cut
            self.db.executescript(SCHEMA)
        except sqlite3.DatabaseError as e:
            self.db.close()
            raise ConfigError(
                f"{self.root / RunDir.DATASET} is not a readable dataset index ({e}); "
                "restore it from a copy, or start a new run"
            ) from e
        self._counts: dict[tuple[str, str, bool], int] = {}
        self._dirs: set[Path] = set()  # image folders checked to lie inside the run
        # crops written by this process, by their pixels: a repeated view (the agent back at a pose,
        # the scene unchanged: half of an episode's crops) is a hard link of the first file
        self._by_pixels: dict[bytes, Path] = {}
        self._real: Path | None = None  # images/ resolved (file_path)
        # the saved (run, segment, step, const, prop) keys, read at the first add: one writer a run
        # (its lock), so a key added is known here without asking the index each time
        self._keys: set[tuple[str, int, int, str, str]] | None = None
        for t, p, pos, n in self.db.execute("SELECT type, prop, positive, COUNT(*) FROM samples GROUP BY 1, 2, 3"):
            self._counts[(t, p, bool(pos))] = n

    @classmethod
    def open(cls, root: Path) -> Dataset:
        """Open (or create) a dataset and remove what a killed process left half-written."""
        ds = cls(root)
        ds.repair()
        return ds

    def repair(self) -> int:
        """Delete this dataset's own temporary files (``.NAME.png.PID.HEX.tmp``, or ``*.png.tmp`` of older
        palops, that a killed writer left); returns how many.

        Nothing else is deleted: a PNG that no row refers to (renamed into place just before a kill)
        is harmless and is overwritten if the same sample is saved again; a file of anyone else's
        under ``images/`` is left alone.
        """
        removed = 0
        for p in [*self.images.rglob("*.png.tmp"), *self.images.rglob(".*.png.*.tmp")]:
            if p.is_file() and not p.is_symlink():
                p.unlink()
                removed += 1
        return removed

    def sync(self) -> None:
        """Make every saved sample durable against a power cut: the crops written since the last
        sync and the index (its write-ahead log synced and copied into the database)."""
        os.sync()
        self.db.execute("PRAGMA wal_checkpoint(PASSIVE)")

    def close(self) -> None:
        if self.db is not None:
            self.db.close()
            self.db = None  # type: ignore[assignment]

    # --- writing ----------------------------------------------------------------------------
    def add(
        self,
        *,
        run: str,
        scene: str,
        segment: int,
        step: int,
        const: str,
        type: str,
        prop: str,
        positive: bool,
        crop: np.ndarray,
        box,
        pose,
        detector: str,
        source: str,
        truth: bool | None = None,
    ) -> int | None:
        """Save one sample; returns its id, or None when that key is already saved."""
        value = prop if positive else f"not_{prop}"
        rel = f"images/{type}/{run}-{segment}-{step:06d}-{const}.png"
        path = self.root / rel
        if self._keys is None:
            self._keys = {
                (r, int(g), int(st), c, p)
                for r, g, st, c, p in self.db.execute("SELECT run, segment, step, const, prop FROM samples")
            }
        ident = (run, int(segment), int(step), const, prop)
        if ident in self._keys:
            return None
        if not path.exists():  # one crop can carry several properties of its object
            if path.parent not in self._dirs:  # checked once a folder: resolving is a system call a part
                path.parent.mkdir(parents=True, exist_ok=True)
                if not path.parent.resolve().is_relative_to(self.root.resolve()):
                    raise ConfigError(f"{path.parent} leads out of the run {self.root} (a link); nothing written")
                self._dirs.add(path.parent)
            a = np.ascontiguousarray(crop)
            h = hashlib.blake2b(a.data, digest_size=16, person=str(a.shape).encode()[:16]).digest()
            src = self._by_pixels.get(h)
            if src is None or not src.is_file() or not _link_crop(src, path):
                _write_png(path, a)
                self._by_pixels[h] = path
            _keep(str(path), a)
        cur = self.db.execute(
            "INSERT INTO samples (run, scene, segment, step, const, type, prop, value, positive, x0, y0, x1, y1,"
            " pose_x, pose_y, pose_yaw, pose_horizon, detector, source, file, truth, created)"
            " VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)",
            (
                run,
                scene,
                segment,
                step,
                const,
                type,
                prop,
                value,
                int(positive),
                *map(int, box),
                *map(float, pose),
                detector,
                source,
                rel,
                None if truth is None else int(truth),
                time.time(),
            ),
        )
        self._keys.add(ident)
        key = (type, prop, bool(positive))
        self._counts[key] = self._counts.get(key, 0) + 1
        return int(cur.lastrowid or 0)

    def rollback(self, after_step: int, before_segment: int) -> int:
        """Delete what earlier segments saved after step ``after_step``: a stopped process's samples
        past its last checkpoint, which the resumed episode takes again (so nothing is stored twice).
        Their crops go too, unless another row still names the file. Returns how many rows went."""
        rows = self.db.execute(
            "SELECT id, file, type, prop, positive FROM samples WHERE step > ? AND segment < ?",
            (int(after_step), int(before_segment)),
        ).fetchall()
        if not rows:
            return 0
        self.db.execute("BEGIN")  # one transaction: a kill here leaves every row or none
        self.db.executemany("DELETE FROM samples WHERE id=?", [(r[0],) for r in rows])
        self.db.execute("COMMIT")
        self._keys = None  # read again at the next add
        for _, _, t, p, pos in rows:
            key = (t, p, bool(pos))
            self._counts[key] = self._counts.get(key, 0) - 1
        for f in {r[1] for r in rows}:
            forget_crops(self.root / f)
            if not self.db.execute("SELECT 1 FROM samples WHERE file=?", (f,)).fetchone():
                try:
                    self.file_path(f).unlink(missing_ok=True)
                except ConfigError:  # a name outside images/: never touched
                    pass
        return len(rows)

    # --- reading ----------------------------------------------------------------------------
    def count(self, type: str, prop: str, positive: bool) -> int:
        """Samples of (type, prop) with the value ``positive``."""
        return self._counts.get((type, prop, bool(positive)), 0)

    def counts(self) -> dict[tuple[str, str, bool], int]:
        """(type, prop, value) -> samples."""
        return dict(self._counts)

    def __len__(self) -> int:
        return sum(self._counts.values())

    def scenes_and_sources(self) -> tuple[set[str], set[str]]:
        """The scenes and the sources ('gt', 'observe', 'passive', ...) the samples come from."""
        sc = {r[0] for r in self.db.execute("SELECT DISTINCT scene FROM samples")}
        so = {r[0] for r in self.db.execute("SELECT DISTINCT source FROM samples")}
        return sc, so

    def samples(self, type: str | None = None, prop: str | None = None) -> list[Sample]:
        """The samples, optionally of one type and property, in insertion order."""
        q, args = "SELECT * FROM samples", []
        cond = []
        if type is not None:
            cond.append("type=?")
            args.append(type)
        if prop is not None:
            cond.append("prop=?")
            args.append(prop)
        if cond:
            q += " WHERE " + " AND ".join(cond)
        out = []
        for r in self.db.execute(q + " ORDER BY id", args):
            out.append(
                Sample(
                    r[0],
                    r[1],
                    r[2],
                    r[3],
                    r[4],
                    r[5],
                    r[6],
                    r[7],
                    r[8],
                    bool(r[9]),
                    (r[10], r[11], r[12], r[13]),
                    (r[14], r[15], r[16], r[17]),
                    r[18],
                    r[19],
                    r[20],
                    None if r[21] is None else bool(r[21]),
                )
            )
        return out

    def last_step(self, run: str) -> tuple[int, int]:
        """(segment, step) of the run's last sample, (-1, -1) when none."""
        r = self.db.execute("SELECT MAX(segment), MAX(step) FROM samples WHERE run=?", (run,)).fetchone()
        return (r[0] if r[0] is not None else -1), (r[1] if r[1] is not None else -1)

    def label_accuracy(self) -> tuple[int, int]:
        """(samples whose label matches the simulator's value, samples audited)."""
        r = self.db.execute(
            "SELECT SUM(positive = truth), COUNT(truth) FROM samples WHERE truth IS NOT NULL"
        ).fetchone()
        return int(r[0] or 0), int(r[1] or 0)

    def read_crop(self, rel: str) -> np.ndarray:
        """The RGB pixels of a sample's crop (``Sample.file``): those this process kept when it wrote
        the file (:data:`KEPT_BYTES`), else the PNG read (:meth:`file_path`); OSError where it cannot
        be read."""
        hit = _kept(str(self.root / rel))
        if hit is not None:
            return hit
        from PIL import Image

        with Image.open(self.file_path(rel)) as im:
            return np.asarray(im.convert("RGB"))

    def file_path(self, rel: str) -> Path:
        """The crop file of a sample, refused when the index points outside this dataset's images/.

        An index is data from disk: a name such as ``../../etc/hostname`` in it must not make palop
        read (or copy) a file elsewhere.
        """
        if self.images.is_symlink():
            raise ConfigError(f"{self.images} is a link out of the run {self.root}; refusing to read through it")
        if self._real is None:  # where images/ really is, resolved once (each file is still resolved)
            real = self.images.resolve()
            if not real.is_relative_to(self.root.resolve()):
                raise ConfigError(f"{self.images} is a link out of the run {self.root}; refusing to read through it")
            self._real = real
        p = (self.root / rel).resolve()
        if not p.is_relative_to(self._real):
            raise ConfigError(
                f"{self.root / RunDir.DATASET}: sample file {rel!r} lies outside {self.images}; "
                "the index was altered or is not palop's"
            )
        return p

    def export_imagefolder(self, out: Path, link: bool = False) -> int:
        """``OUT/TYPE-PROP/VALUE/*.png`` (torchvision's ImageFolder layout, one folder a pair)."""
        out = Path(out)
        if out.exists() and any(out.iterdir()):
            raise ConfigError(f"{out} exists and is not empty; choose another --imagefolder directory")
        import re

        n = 0
        name = re.compile(r"[a-z][a-z0-9_-]*")
        for s in self.samples():
            for part in (s.type, s.prop, s.value):  # index strings become folder names: plain names only
                if not name.fullmatch(part):
                    raise ConfigError(
                        f"{self.root / RunDir.DATASET}: sample {s.id} names {part!r}, not a plain name; "
                        "the index was altered or is not palop's"
                    )
            d = out / f"{s.type}-{s.prop}" / s.value
            d.mkdir(parents=True, exist_ok=True)
            src = self.file_path(s.file)
            dst = d / f"{s.id:07d}.png"
            if link:
                os.link(src, dst)
            else:
                shutil.copyfile(src, dst)
            n += 1
        return n
