"""Docstrings say what and why: public functions and classes of src/ have one (a floor kept by this test)."""

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "palop"
# methods that implement a documented interface (Environment, Detector, Planner, ...) inherit its doc
INTERFACE = {
    "reset",
    "step",
    "detect",
    "plan",
    "close",
    "ground_truth",
    "train",
    "render",
    "object_properties",
    "set_properties",
    "is_free",
    "bounds",
    "camera_height",
}


def _public(tree):
    def visit(node, cls=None):
        for n in ast.iter_child_nodes(node):
            if isinstance(n, (ast.FunctionDef, ast.ClassDef)) and not n.name.startswith("_"):
                if not (cls and n.name in INTERFACE):
                    yield n
                if isinstance(n, ast.ClassDef):
                    yield from visit(n, n.name)

    return list(visit(tree))


def test_public_functions_and_classes_have_docstrings():
    missing, total = [], 0
    for f in sorted(SRC.rglob("*.py")):
        for n in _public(ast.parse(f.read_text())):
            total += 1
            if not ast.get_docstring(n):
                missing.append(f"{f.relative_to(SRC)}:{n.lineno} {n.name}")
    assert total > 400
    share = 1 - len(missing) / total
    assert share >= 0.95, f"{share:.1%} have docstrings; missing: " + ", ".join(missing)


ROOT = SRC.parents[1]
# what palop generated and the repository keeps: the shipped summaries the tables are made from,
# the benchmark figures docs/benchmarks.md cites, and the figures of the docs
GENERATED = (
    "docs/results/paper/",
    "docs/results/validation/",
    "docs/results/development/",
    "docs/results/final/summary",
    "docs/results/final/cells",
    "docs/results/final/targets",
    "docs/results/runs.json",
    "benchmarks/results/",
    "docs/images/",
)


def _tracked() -> list[Path]:
    import subprocess

    out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout.decode()
    return [ROOT / f for f in out.split("\0") if f and (ROOT / f).is_file() and not (ROOT / f).is_symlink()]


def test_the_docs_site_builds_strict(tmp_path):
    """`mkdocs build --strict`: a broken link, a page missing from the nav or a docstring the API
    reference cannot render fails the build (the CLI reference is made from the commands' help)."""
    import os
    import subprocess
    import sys

    import pytest

    pytest.importorskip("mkdocs")
    pytest.importorskip("mkdocstrings")
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    r = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(tmp_path / "site")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    cli = (tmp_path / "site" / "reference" / "cli" / "index.html").read_text()
    assert "palop experiment run" in cli and "--method" in cli  # made from the commands' help
    api = (tmp_path / "site" / "reference" / "api" / "learn" / "index.html").read_text()
    assert "PropertyClassifier" in api  # made from the docstrings


def test_generated_data_is_at_most_a_fifth_of_the_repository_and_no_file_is_stored_twice():
    import hashlib

    files = _tracked()
    size = {f: f.stat().st_size for f in files}
    generated = sum(s for f, s in size.items() if str(f.relative_to(ROOT)).startswith(GENERATED))
    assert generated <= 0.2 * sum(size.values()), f"generated data is {generated / sum(size.values()):.0%} of the bytes"
    seen: dict[str, Path] = {}
    for f in files:
        if size[f] == 0:
            continue  # empty package markers
        h = hashlib.sha256(f.read_bytes()).hexdigest()
        assert h not in seen, f"{f.relative_to(ROOT)} is a byte-identical copy of {seen[h].relative_to(ROOT)}"
        seen[h] = f
