"""The README is a path a newcomer follows: its blocks are checked here, and run in order.

Fast checks (every `make test`): every fenced block says what it is (sh, python, toml, text), every
`palop` command in an `sh` block names a real subcommand and real options, every script and Make
target it names exists, the TOML example loads, every link points inside the repository, the
results tables are generated from the shipped summary.

The slow test (`make test-slow`) copies the working tree to a scratch folder (what a fresh clone
holds) and runs every `sh` and `python` block there, in README order, each command as written except
for the substitutions below, which shorten the long jobs; each substitution must match the README
text, so the table cannot drift from it. It writes the commands and their times to
``$PALOP_README_TIMES`` (default: ``readme-times.json`` in pytest's temporary folder).
"""

from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
LANGS = {"sh", "python", "toml", "text"}

# command as the README has it -> what the slow test runs (shorter budgets, fewer frames)
SHORTEN = {
    "make run": "palop demo --iterations 300 --out runs/demo",
    "make test": "true  # the test suite is what runs this walk",
    "--scene bathroom_21 --out runs/b21-paper": "--scene bathroom_21 --out runs/b21-paper --iterations 150",
    "--scene bathroom_21 --out runs/b21-palop": "--scene bathroom_21 --out runs/b21-palop --iterations 150",
    "palop experiment run experiments/grid-methods.toml  ": (
        "palop experiment run experiments/grid-methods.toml --iterations 150  "
    ),
    "--variants palop-gtd,paper-gtd": "--variants palop-gtd,paper-gtd --iterations 150",
}
# the docs site's pages: their blocks are checked as the README's are (the slow walk is the README's)
DOCS = sorted((ROOT / "docs").rglob("*.md"))
MAX_README_LINES = 250


def blocks(text: str | None = None, where: str = "README.md") -> list[tuple[str, str, int]]:
    """(language, body, line of the opening fence) of every fenced block, in order."""
    text = README.read_text() if text is None else text
    out, lang, body, start = [], None, [], 0
    for n, line in enumerate(text.splitlines(), 1):
        if line.startswith("```"):
            if lang is None:
                lang, body, start = line[3:].strip(), [], n
            else:
                out.append((lang, "\n".join(body), start))
                lang = None
        elif lang is not None:
            body.append(line)
    assert lang is None, f"{where}:{start}: a block is never closed"
    return out


def commands(body: str) -> list[str]:
    """The commands of an sh block: one a line, comments and blank lines dropped (a `\\` joins lines)."""
    out, cur = [], ""
    for line in body.splitlines():
        if line.rstrip().endswith("\\"):
            cur += line.rstrip()[:-1] + " "
            continue
        cur += line
        if cur.strip() and not cur.strip().startswith("#"):
            out.append(cur.strip())
        cur = ""
    return out


def _pages():
    """(name, text) of the README and of every page of the docs site."""
    yield "README.md", README.read_text()
    for p in DOCS:
        yield str(p.relative_to(ROOT)), p.read_text()


def test_every_block_says_what_it_is():
    for where, text in _pages():
        for lang, _, line in blocks(text, where):
            assert lang in LANGS, f"{where}:{line}: a block must be one of {sorted(LANGS)}, not {lang!r}"


def test_the_readme_is_short_and_names_no_path_outside_the_repository():
    """A front door: at most MAX_README_LINES lines; neither it nor a docs page points outside the
    repository (a folder a user of the repository does not have)."""
    assert len(README.read_text().splitlines()) <= MAX_README_LINES
    for where, text in _pages():
        assert not re.search(r"\.\./(shared|\.library)|(?<![\w.])\.\./\.\./", text), f"{where} names a path outside the repository"


def _palop_command(tokens: list[str]):
    import typer

    from palop.cli import app

    c = typer.main.get_command(app)
    rest = tokens[1:]
    while getattr(c, "commands", None) and rest and rest[0] in c.commands:
        c, rest = c.commands[rest[0]], rest[1:]
    return c, rest


def test_sh_blocks_name_real_commands_options_scripts_and_targets():
    make_targets = set(re.findall(r"^([a-z][a-z-]*):", (ROOT / "Makefile").read_text(), re.M))
    for page, text in _pages():
        for lang, body, line in blocks(text, page):
            if lang == "sh":
                for cmd in commands(body):
                    _check_command(cmd, f"{page}:{line}: {cmd}", make_targets)


def _check_command(cmd: str, where: str, make_targets: set[str]) -> None:
    """A command of an sh block: a real Make target, an existing script, or a real palop command with
    real options; no placeholder in capitals."""
    tokens = shlex.split(cmd, comments=True)
    if tokens[0] == "make":
        assert set(tokens[1:]) <= make_targets, where
    elif tokens[0] == "python":
        assert (ROOT / tokens[1]).is_file(), where
    elif tokens[0].startswith("scripts/"):  # one of the repository's own scripts, runnable as it is
        assert (ROOT / tokens[0]).is_file() and os.access(ROOT / tokens[0], os.X_OK), where
    else:
        assert tokens[0] == "palop", where
        c, rest = _palop_command(tokens)
        assert not getattr(c, "commands", None), f"{where}: not a command"
        known = {o for p in c.params for o in getattr(p, "opts", [])}
        for t in rest:
            if t.startswith("-"):
                assert t.split("=")[0] in known, f"{where}: {t} is not an option of {c.name}"
    assert not re.search(r"\b[A-Z]{4,}\b", cmd.split("#")[0]), f"{where}: a placeholder"


def test_the_toml_example_loads(tmp_path):
    """The experiment file of the methods guide loads as it is written there."""
    from palop.experiments import load_config

    page = ROOT / "docs/guides/method.md"
    (toml,) = [b for lang, b, _ in blocks(page.read_text(), "docs/guides/method.md") if lang == "toml"]
    p = tmp_path / "mine.toml"
    p.write_text(toml)
    cfg = load_config(p)
    assert len(cfg.scenes) == 20 and cfg.variants[:2] == ["paper-gtd", "palop-gtd"]
    assert all(rc.agent.budget.iterations == 2000 for rc in cfg.method_configs.values())
    assert "palop-minus-rebalance-gtd" in cfg.variants


def test_links_stay_inside_the_repository():
    text = README.read_text()
    for target in re.findall(r"\]\(([^)]+)\)", text):
        if target.startswith(("http://", "https://", "#")):
            continue
        assert not target.startswith(".."), f"README links outside the repository: {target}"
        assert (ROOT / target.split("#")[0]).exists(), f"README links a missing file: {target}"
    # the docs pages' links are checked by the site's strict build (tests/test_docs.py)


def test_the_shortening_table_matches_the_readme():
    text = README.read_text()
    for k in SHORTEN:
        assert k in text, f"SHORTEN names {k!r}, which the README no longer has"


def _scratch(dst: Path) -> None:
    """The working tree's files (tracked and untracked, not ignored), as a fresh clone would hold them."""
    files = subprocess.run(
        ["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT, capture_output=True, check=True
    ).stdout.decode().split("\0")
    for f in filter(None, files):
        src = ROOT / f
        if src.is_symlink():  # a tracked link, as git checks it out
            (dst / f).parent.mkdir(parents=True, exist_ok=True)
            (dst / f).symlink_to(os.readlink(src))
        elif src.is_file():
            (dst / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst / f)


def test_the_results_tables_are_generated_from_the_shipped_summaries():
    """The README's headline table, the results page's tables and its table of protocol runs are what
    scripts/tables.py makes of the shipped data their marker lines name: a number typed by hand, or
    a summary changed without the tables (or the other way round), fails here."""
    r = subprocess.run([sys.executable, str(ROOT / "scripts/tables.py"), "--check"], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout


def test_the_final_runs_summary_holds_every_variant_on_the_test_scenes():
    """docs/results/paper/ holds the final protocol run's summary.json and cells.csv.gz: its summary.json
    has, per variant, the figures the README reports, over the 20 test scenes and 3 seeds (one
    baseline a scene), and its cells.csv scores every one of those cells. The README's headline and
    the results page's table are made from it until the pre-registered test run ships
    docs/results/final/summary.json, and from that one after."""
    from palop.experiments.summary import cell_scores, load_cells, summarize

    final = ROOT / "docs/results/paper"
    summary = json.loads((final / "summary.json").read_text())
    fields = {"coverage", "f1_learned_pairs", "f1_all_present_pairs", "precision", "recall", "scenes", "seeds", "cells"}
    for variant, seeds in (("gtd", 3), ("nd", 3), ("offline", 1)):
        v = summary["variants"][variant]
        assert fields <= set(v), f"{variant}: {sorted(fields - set(v))} missing"
        assert (v["scenes"], v["seeds"], v["cells"]) == (20, seeds, 20 * seeds), variant
        assert 0 <= v["precision"] <= 1 and 0 <= v["coverage"] <= 1
    cells = load_cells(final / "cells.csv.gz")
    # the summary is what its cells.csv gives (stored once: the per-cell scores are the csv's)
    assert summarize([{**c, "scores": cell_scores(c["evaluation"])} for c in cells]) == summary["variants"]
    assert "per_cell" not in summary
    assert {c["scene"].rsplit("_", 1)[1] for c in cells} == {"25", "26", "27", "28", "29"}  # the test split
    assert len(cells) == 20 * 3 * 2 + 20
    # the headline is the paper run's until the pre-registered test run ships, then the test run's
    source = "final" if (ROOT / "docs/results/final/summary.json").exists() else "paper"
    marker = next(s for s in README.read_text().splitlines() if s.startswith("<!-- headline-table:"))
    assert f"from docs/results/{source}/summary.json" in marker
    results = (ROOT / "docs/results.md").read_text().splitlines()
    assert f"from docs/results/{source}/summary.json" in next(s for s in results if s.startswith("<!-- results-table:"))
@pytest.mark.slow
def test_the_readme_runs_top_to_bottom(tmp_path):
    work = tmp_path / "clone"
    work.mkdir()
    _scratch(work)
    env = dict(os.environ)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    times = []
    for lang, body, line in blocks():
        if lang == "sh":
            for k, v in SHORTEN.items():  # on the block's text, as the keys were matched against it
                body = body.replace(k, v)
            steps = commands(body)
        elif lang == "python":
            script = work / f"readme_block_{line}.py"
            script.write_text(body)
            steps = [f"python {script.name}"]
        else:
            continue
        for cmd in steps:
            t = time.perf_counter()
            r = subprocess.run(["bash", "-c", cmd], cwd=work, env=env, capture_output=True, text=True, timeout=1500)
            dt = time.perf_counter() - t
            times.append({"line": line, "command": cmd, "seconds": round(dt, 1), "rc": r.returncode})
            print(f"README.md:{line}: {dt:6.1f} s  {cmd}", flush=True)
            assert r.returncode == 0, f"README.md:{line}: `{cmd}` exited {r.returncode}:\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    dest = Path(os.environ.get("PALOP_README_TIMES", tmp_path / "readme-times.json"))
    dest.write_text(json.dumps({"total_seconds": round(sum(x["seconds"] for x in times), 1), "steps": times}, indent=1))
