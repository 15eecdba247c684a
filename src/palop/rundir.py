"""A run directory and every file name in it; no other module spells them.

A run directory holds one agent run on one scene::

    config.json      the resolved RunConfig (``palop.config``), written before the run starts
    trace.jsonl      one JSON object a line: start, each action (plan, outcome, state change), end
    dataset.sqlite   the index of T[t,p] (``palop.learn.datasets``), crops under images/
    models/          TYPE-PROP.pt (weights only) and TYPE-PROP.json (how it was trained)
    map-K.npz        the occupancy map, path and anchors at the end of segment K
    summary.json     what the run did (counts, objects, pairs, label audit)
    frames.sqlite    small JPEG frames with the detections and anchors of each (``palop view``)
    checkpoint.npz   the episode's state after the last high-level action, as data (resume continues from it)
    evaluation.json  precision, recall, F1 per pair on a ground-truth set
    report.html      the run's report
    view.html        the run viewer (``palop view``)
    done.json        a pipeline step (an experiment cell) finished

It is never overwritten: a run continues with ``--resume`` or goes to another directory.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any

from .errors import ConfigError

__all__ = ["RunDir", "RunLock", "RunLockedError", "write_json", "to_int", "die_with_parent"]

_NAME = re.compile(r"[a-z][a-z0-9_-]*")


def write_json(path: Path, data: Any, indent: int = 1) -> None:
    """Write JSON atomically (a temporary file renamed over the target)."""
    from .safeio import atomic_write

    atomic_write(path, json.dumps(data, indent=indent, default=str))


class RunLockedError(ConfigError):
    """A run directory (or experiment cell) is being written by another process."""


class RunLock:
    """``fcntl.flock`` on a directory's lock file, held for as long as the writer runs.

    The kernel drops the lock when the holder dies (``kill -9`` too), so a stale lock file never
    blocks a retry; the file keeps the last holder's pid for the message.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._fh = None

    def __enter__(self) -> RunLock:
        import fcntl

        from .safeio import open_nofollow

        self.path.parent.mkdir(parents=True, exist_ok=True)
        fh = open_nofollow(self.path)
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            holder = fh.read().strip() or "unknown"
            fh.close()
            raise RunLockedError(
                f"{self.path.parent} is in use by another palop process (pid {holder}); "
                "wait for it to finish or stop it"
            ) from None
        fh.seek(0)
        fh.truncate()
        fh.write(str(os.getpid()))
        fh.flush()
        self._fh = fh  # type: ignore[assignment]
        return self

    def __exit__(self, *exc) -> None:
        if self._fh is not None:
            self._fh.close()  # closing releases the flock
            self._fh = None


class RunDir:
    """The files of one run directory (see the module docstring)."""

    CONFIG, TRACE, SUMMARY, DONE = "config.json", "trace.jsonl", "summary.json", "done.json"
    EVALUATION, REPORT, MODELS, DATASET = "evaluation.json", "report.html", "models", "dataset.sqlite"
    LOCK = ".lock"
    CHECKPOINT = "checkpoint.npz"
    FRAMES, VIEW = "frames.sqlite", "view.html"

    def __init__(self, root: Path | str) -> None:
        self.root = Path(root)

    def __fspath__(self) -> str:
        return str(self.root)

    def __repr__(self) -> str:
        return f"RunDir({str(self.root)!r})"

    # --- paths ------------------------------------------------------------------------------------
    @property
    def config(self) -> Path:
        return self.root / self.CONFIG

    @property
    def trace(self) -> Path:
        return self.root / self.TRACE

    @property
    def summary(self) -> Path:
        return self.root / self.SUMMARY

    @property
    def done(self) -> Path:
        return self.root / self.DONE

    @property
    def evaluation(self) -> Path:
        return self.root / self.EVALUATION

    @property
    def report(self) -> Path:
        return self.root / self.REPORT

    @property
    def models(self) -> Path:
        return self.root / self.MODELS

    @property
    def dataset(self) -> Path:
        return self.root / self.DATASET

    @property
    def lockfile(self) -> Path:
        return self.root / self.LOCK

    def lock(self) -> RunLock:
        """An exclusive lock on the directory for its writer (``with rd.lock(): ...``).

        Raises:
            RunLockedError: another live process holds it (the message names its pid).
        """
        return RunLock(self.lockfile)

    @property
    def checkpoint(self) -> Path:
        return self.root / self.CHECKPOINT

    @property
    def frames(self) -> Path:
        return self.root / self.FRAMES

    @property
    def view(self) -> Path:
        return self.root / self.VIEW

    def model(self, type_name: str, prop: str) -> Path:
        """The weights file of rho[type, prop]; names outside PDDL's grammar (``../x``) are refused."""
        for n in (type_name, prop):
            if not _NAME.fullmatch(n):
                raise ConfigError(f"{n!r} is not a PDDL name, so it cannot name a model file in {self.models}")
        if self.models.is_symlink():
            raise ConfigError(f"{self.models} is a symbolic link; palop does not write through links (remove it)")
        return self.models / f"{type_name}-{prop}.pt"

    def map(self, segment: int) -> Path:
        """The occupancy map file of a segment."""
        return self.root / f"map-{segment}.npz"

    def maps(self) -> list[Path]:
        """Every segment's map file."""
        return sorted(self.root.glob("map-*.npz"))

    # --- state ------------------------------------------------------------------------------------
    def is_run(self) -> bool:
        """True when the directory holds a run (its config was written)."""
        return self.config.exists()

    def is_empty(self) -> bool:
        """True when the directory is missing or empty."""
        return not self.root.exists() or not any(p.name != self.LOCK for p in self.root.iterdir())

    def read_json(self, path: Path) -> dict:
        """A JSON file of the run, or ConfigError naming it when it is missing or cut."""
        try:
            return json.loads(Path(path).read_text())
        except FileNotFoundError as e:
            raise ConfigError(f"{path} is missing: is {self.root} a finished palop run?") from e
        except json.JSONDecodeError as e:
            raise ConfigError(f"{path} is not valid JSON ({e.msg} at line {e.lineno}); the file is damaged") from e

    def read_config(self) -> dict:
        """The run's saved config."""
        return self.read_json(self.config)

    def write_config(self, data: dict) -> None:
        """Save the run's config (atomically)."""
        write_json(self.config, data, indent=2)

    def write_summary(self, data: dict) -> None:
        """Save the run's summary (atomically)."""
        write_json(self.summary, data, indent=2)

    def run_config(self):
        """The run's config tree (:class:`palop.config.RunConfig`) from config.json, older layouts
        upgraded; None when the run has none. Readers take the config from here, never by key."""
        from .config import ConfigKeyError, RunConfig, from_dict, upgrade_legacy

        if not self.config.exists():
            return None
        raw = self.read_config()
        run = raw.get("run") if isinstance(raw, dict) else None
        if not isinstance(run, dict):
            raise ConfigError(f"{self.config} has no 'run' table: not a config palop wrote")
        try:
            return from_dict(RunConfig, upgrade_legacy(run))
        except ConfigKeyError as e:
            raise ConfigKeyError(e.path, e.detail, str(self.config)) from None

    def detector(self) -> str:
        """The run's detector spec (``gt`` for a run without a config)."""
        cfg = self.run_config()
        return cfg.detector.spec if cfg is not None else "gt"

    def scene(self) -> str | None:
        """The run's scene."""
        cfg = self.run_config()
        return cfg.env.scene if cfg is not None else None

    def load_map(self, path: Path) -> Any:
        """A map file of the run (``np.load`` without pickles), or a ConfigError naming it."""
        import zipfile

        import numpy as np

        try:
            return np.load(path, allow_pickle=False)
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
            raise ConfigError(f"{path}: not a readable map of the run ({type(e).__name__})") from None

    def records(self):
        """The trace's records, in order: each line that is a JSON object (a line cut by a kill, or
        one that is not an object, is skipped; bytes that are not UTF-8 are replaced)."""
        if not self.trace.exists():
            return
        with open(self.trace, encoding="utf-8", errors="replace") as fh:
            for line in fh:
                try:
                    rec = json.loads(line)
                except ValueError:
                    continue
                if isinstance(rec, dict):
                    yield rec

    def segments(self) -> tuple[int, int]:
        """(segments started so far, iterations done) from the trace."""
        segs, its = 0, 0
        for rec in self.records():
            if rec.get("event") == "start":
                segs += 1
            its = max(its, to_int(rec.get("iteration", rec.get("iterations", 0))))
        return segs, its


_CODE: dict | None = None


def code_version() -> dict:
    """The palop that runs: its version, where it is imported from, and, when that is a git checkout,
    its commit and whether its source differs from it (``dirty``). Read once a process; a cell keeps
    it in ``cell.json``, so each result names the code that made it."""
    global _CODE
    if _CODE is None:
        import subprocess

        from . import __version__

        src = Path(__file__).resolve().parent
        out: dict = {"version": __version__, "path": str(src)}
        try:
            git = ["git", "-C", str(src)]
            r = subprocess.run([*git, "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10)
            if r.returncode == 0:
                out["commit"] = r.stdout.strip()
                st = subprocess.run(
                    [*git, "status", "--porcelain", "--", "."], capture_output=True, text=True, timeout=10
                )
                out["dirty"] = bool(st.stdout.strip()) if st.returncode == 0 else None
        except (OSError, subprocess.SubprocessError):  # no git here: the version is what there is
            pass
        _CODE = out
    return dict(_CODE)


def to_int(v: Any) -> int:
    """An iteration count from a trace record: 0 for anything that is not a finite number."""
    try:
        return int(v or 0)
    except (TypeError, ValueError, OverflowError):
        return 0


def die_with_parent() -> None:
    """In a worker process: be killed when the parent dies, even by ``kill -9`` (Linux's parent-death
    signal; elsewhere, nothing), so no orphan keeps running, memory and cell locks after it."""
    import ctypes
    import signal

    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
    except OSError:  # not glibc: no parent-death signal here
        return
    PR_SET_PDEATHSIG = 1
    libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    if os.getppid() == 1:  # the parent died before the signal was armed
        os._exit(1)
