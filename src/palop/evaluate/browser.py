"""Headless Chromium (Debian's ``chromium``) for the pages palop writes: screenshots and the DOM after load."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

from ..errors import ConfigError

__all__ = ["chromium", "screenshot", "dump_dom"]


def chromium() -> str:
    """The Chromium executable, or ConfigError saying how to install it."""
    exe = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
    if exe is None:
        raise ConfigError(
            "no Chromium found: apt install chromium (or, as root, bash scripts/setup-system.sh --browser)"
        )
    return exe


def _args(extra: list[str]) -> list[str]:
    # no network: every page palop writes is self-contained; --no-sandbox for root in containers
    return [
        chromium(),
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--no-first-run",
        "--disable-extensions",
        "--proxy-server=127.0.0.1:9",
        "--proxy-bypass-list=<-loopback>",
        *extra,
    ]


def _uri(page: Path, fragment: str) -> str:
    return Path(page).resolve().as_uri() + (f"#{fragment}" if fragment else "")


def screenshot(page: Path, out: Path, width: int = 1200, height: int | None = None, fragment: str = "") -> Path:
    """Render ``page`` (``#fragment`` appended) at ``width`` x ``height`` and save a PNG.

    ``height=None``: the whole page, rendered 16000 px tall (Chromium's limit is near 16384) and cut
    below its last non-blank row."""
    tall = height or 16000
    subprocess.run(
        _args(
            [
                f"--window-size={width},{tall}",
                "--hide-scrollbars",
                f"--screenshot={Path(out).resolve()}",
                _uri(page, fragment),
            ]
        ),
        check=True,
        capture_output=True,
        timeout=180,
    )
    if height is None:
        import numpy as np
        from PIL import Image

        im = Image.open(out).convert("RGB")
        a = np.asarray(im)
        rows = np.nonzero((a != a[-1:, :, :]).any(axis=(1, 2)))[0]  # rows that differ from the bottom one
        bottom = int(rows.max()) + 21 if len(rows) else a.shape[0]
        im.crop((0, 0, a.shape[1], min(bottom, a.shape[0]))).save(out)
    return Path(out)


def dump_dom(page: Path, fragment: str = "", budget_ms: int = 5000, width: int = 1400, height: int = 1000) -> str:
    """The page's DOM once its scripts have run (``--virtual-time-budget``), as HTML text."""
    r = subprocess.run(
        _args(
            [
                f"--window-size={width},{height}",
                f"--virtual-time-budget={budget_ms}",
                "--dump-dom",
                _uri(page, fragment),
            ]
        ),
        check=True,
        capture_output=True,
        timeout=120,
        text=True,
    )
    return r.stdout
