"""The built wheel works on its own: built from the tree, installed into a fresh venv outside it.

Slow tier (`make test-slow`). `python -m build --wheel --no-isolation` makes the wheel (no download:
the build backend is the one installed); a fresh venv outside the source tree gets it with
`pip install --no-deps`, and palop's dependencies come from the development venv's site-packages
through a path file (this machine installs from its local wheels only; a user's `pip install
palop-*.whl` fetches them). Then `palop --version`, `palop extend grid` and a grid run, in a folder
that is not the repository, so nothing is read from src/.
"""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# what a run needs from the package and must therefore be inside the wheel
SHIPPED = (
    "palop/perception/weights/detector.pt",
    "palop/perception/weights/detector.json",
    "palop/domains/household.pddl",
    "palop/domains/grid.pddl",
    "palop/config/methods/paper.toml",
    "palop/config/methods/palop.toml",
    "palop/py.typed",
)


@pytest.mark.slow
def test_the_wheel_installs_and_runs_outside_the_source_tree(tmp_path):
    dist = tmp_path / "dist"
    r = subprocess.run(
        [sys.executable, "-m", "build", "--wheel", "--no-isolation", "-o", str(dist), str(ROOT)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    (wheel,) = dist.glob("palop-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    assert set(SHIPPED) <= names, f"not in the wheel: {sorted(set(SHIPPED) - names)}"
    assert any(n.startswith("palop/evaluate/") and n.endswith(".json") for n in names)  # the paper's table
    assert not any(n.startswith(("tests/", "benchmarks/", "studies/", "docs/")) for n in names)

    env_dir = tmp_path / "fresh"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    py = env_dir / "bin" / "python"
    site = Path(
        subprocess.run(
            [str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    )
    (site / "palop-deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")  # after the venv's own
    r = subprocess.run(
        [str(py), "-m", "pip", "install", "--quiet", "--no-deps", "--no-index", str(wheel)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]

    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["PATH"] = str(env_dir / "bin") + os.pathsep + env.get("PATH", "")

    def palop(*args: str, timeout: int = 300) -> str:
        r = subprocess.run(["palop", *args], cwd=work, env=env, capture_output=True, text=True, timeout=timeout)
        assert r.returncode == 0, f"palop {' '.join(args)}:\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}"
        return r.stdout

    where = subprocess.run(
        [str(py), "-c", "import palop; print(palop.__file__)"],
        cwd=work,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    assert Path(where).is_relative_to(env_dir), f"palop imported from {where}, not the installed wheel"
    from palop import __version__

    assert palop("--version").strip() == f"palop {__version__}"
    palop("extend", "grid", "-o", "out/grid")
    assert any((work / "out" / "grid").glob("*.pddl"))
    out = palop(
        "run", "--env", "grid", "--domain", "grid", "--iterations", "150", "--classifier", "none", "--out", "runs/grid"
    )
    assert (work / "runs" / "grid" / "dataset.sqlite").is_file(), out
