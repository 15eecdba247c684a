"""Docstrings say what and why: public functions and classes of src/ have one (a floor kept by this test)."""

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "palop"
# methods that implement a documented interface (Environment, Detector, Planner, ...) inherit its doc
INTERFACE = {"reset", "step", "detect", "plan", "close", "ground_truth", "train", "render", "object_properties",
             "set_properties", "is_free", "bounds", "camera_height"}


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
