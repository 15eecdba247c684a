"""Do a method's figures hang on how G is made? Every finished cell scored again on a second G design.

The paper's G (``design = "redraw"``) draws every object's values again every 5 poses, at even odds,
and aims most poses at an object: T made to look like that (``rebalance`` towards 50/50,
``mix_others`` setting an object's other properties) may score well on that G and no other. This
collects, for each scene of an experiment, ``G-natural`` (:func:`palop.evaluate.groundtruth.gt_views`
``design = "natural"``: the scene's own values kept, one object's property changed every 25 poses,
poses drawn over the whole room; seed ``G_SEED + 2000``, so no pose is G's or G-train's) and scores
the models of every finished cell on it: each agent cell's (``SCENE/VARIANT-SEED/run/models``) and
the offline baseline's (``SCENE/G-train/models``), as the experiment scored them on G. On G-natural
only the pairs it holds both values of are scored (a pair whose objects all kept one value has no
positives, F1 0 for every method, or nothing to tell apart); on G, every present pair, as the
experiment scored them.

Writes into ``--out`` (default: a scratch folder; ``--save``: ``docs/results/development/g-natural/``)
``cells.csv.gz``, each cell's scores on G-natural (a row a cell: scene, seed, variant and the
summary's per-cell metrics; each run's ``evaluation-natural.json`` keeps its per-pair rows), and
``g_natural.json``, made from that file and the experiment's scores on G: per variant, F1 over all
present pairs, precision, recall and coverage on G and on G-natural, and per change its leave-one-out
effect on F1 and precision on either G. ``--rescore G_CELLS`` makes ``g_natural.json`` again from the
shipped files alone (G_CELLS: the experiment's ``cells.csv.gz``), to the digit. G-natural folders are
kept in each scene's folder of the experiment (``SCENE/G-natural``), beside G, and reused by a later
run.

    python studies/g_natural.py runs/experiments/development [--scenes a,b] [--out DIR] [--save]
    python studies/g_natural.py docs/results/development/g-natural --rescore docs/results/development/cells.csv.gz
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "benchmarks"))
sys.path.insert(0, str(HERE))
from _common import result_line  # noqa: E402

from palop.sim.gl import choose_backend  # noqa: E402

choose_backend()

from ablations import effects  # noqa: E402

from palop.config.tree import G_SEED  # noqa: E402
from palop.evaluate.evaluation import evaluate_run  # noqa: E402
from palop.evaluate.groundtruth import COMPLETE, collect_gt  # noqa: E402
from palop.experiments.summary import METRICS, cell_scores, compare, load_cells, summarize  # noqa: E402

NATURAL_SEED = G_SEED + 2000  # G's is G_SEED, G-train's G_SEED + 1000
SAVE = HERE.parent / "docs" / "results" / "development" / "g-natural"


def natural_set(scene_dir: Path, scene: str, poses: int) -> Path:
    """The scene's G-natural, collected once."""
    g = scene_dir / "G-natural"
    if not (g / COMPLETE).exists():
        if g.exists():  # a stopped collection: made anew
            import shutil

            shutil.rmtree(g)
        collect_gt(scene, g, poses=poses, seed=NATURAL_SEED, design="natural")
    return g


def score_scene(scene_dir: Path, poses: int) -> list[dict]:
    """Every finished cell of one scene scored on its G-natural: cells as :func:`load_cells` gives them."""
    scene = scene_dir.name
    g = natural_set(scene_dir, scene, poses)
    cells = []
    for done in sorted(scene_dir.glob("*/done.json")):
        d = json.loads(done.read_text())
        c = d["cell"]
        if c.get("kind") == "baseline":  # SCENE/offline trained on G-train, SCENE/offline-K on G-train-K
            k = done.parent.name.removeprefix("offline")
            run_dir, variant, seed = scene_dir / f"G-train{k}", c["variant"], int(c.get("seed", 0) or 0)
        else:
            run_dir, variant, seed = done.parent / "run", c["variant"], int(c["seed"])
        if not (run_dir / "models").is_dir():
            continue
        out = done.parent / "evaluation-natural.json"
        if out.exists():
            ev = json.loads(out.read_text())
        else:
            ev = evaluate_run(run_dir, g, variant=variant, out=out)
        # scored on the pairs G-natural holds both values of: a pair whose objects all kept one value
        # has no positives (F1 0 for every method) or no negatives (nothing to tell apart)
        pairs = {k: r for k, r in ev["pairs"].items() if 0 < (r.get("G_pos") or 0) < (r.get("G") or 0)}
        cells.append({"scene": scene, "seed": seed, "variant": variant, "evaluation": {**ev, "pairs": pairs}})
    return cells


# a row a cell of the per-cell file: who it is, then the scores the summary reads (cell_scores)
CELL_KEYS = ("scene", "seed", "variant")
SCORE_KEYS = ("present", "learned", *METRICS)


def write_cell_scores(path: Path, cells: list[dict]) -> None:
    """Each cell's scores, a row a cell, gzip-compressed CSV (floats as repr: they read back the same)."""
    import csv
    import gzip
    import io

    buf = io.StringIO(newline="")
    w = csv.writer(buf)
    w.writerow(CELL_KEYS + SCORE_KEYS)
    for c in sorted(cells, key=lambda c: (c["scene"], c["variant"], c["seed"])):
        w.writerow([c[k] for k in CELL_KEYS] + ["" if c["scores"][k] is None else repr(c["scores"][k]) for k in SCORE_KEYS])
    path.write_bytes(gzip.compress(buf.getvalue().encode(), 9, mtime=0))


def read_cell_scores(path: Path) -> list[dict]:
    """The cells :func:`write_cell_scores` wrote, as dicts with ``scores`` (what summarize and compare read)."""
    import csv
    import gzip

    with gzip.open(path, "rt", newline="") as fh:
        rows = list(csv.DictReader(fh))
    out = []
    for r in rows:
        scores = {k: None if r[k] == "" else (int(r[k]) if k in ("present", "learned") else float(r[k])) for k in SCORE_KEYS}
        out.append({"scene": r["scene"], "seed": int(r["seed"]), "variant": r["variant"], "scores": scores})
    return out


def figures(on_g: list[dict], natural: list[dict]) -> dict:
    """``g_natural.json``'s content from the cells' scores on G and on G-natural."""
    names = {c["scene"] for c in natural}
    on_g = [c for c in on_g if c["scene"] in names]
    both: dict = {"scenes": sorted(names), "seed": NATURAL_SEED, "variants": {}, "ablations": {}}
    s_g, s_n = summarize(on_g), summarize(natural)
    for v in sorted(set(s_g) & set(s_n)):
        keys = ("f1_all_present_pairs", "precision", "recall", "coverage")
        both["variants"][v] = {"G": {k: s_g[v].get(k) for k in keys}, "G_natural": {k: s_n[v].get(k) for k in keys}}
    for v in ("palop-gtd", "paper-gtd"):
        r = compare(natural, v, "offline")
        if r:
            both["variants"].setdefault(v, {})["G_natural_against_offline"] = r
    # each change's leave-one-out on either G, the figures the docs table shows (the full paired
    # comparisons on G are studies/ablations.py's)
    keep = ("f1_all_present_pairs", "precision")

    def slim(eff: dict) -> dict:
        out: dict = {}
        for det, changes in eff.items():
            for ch, r in changes.items():
                lo = r.get("leave_one_out") or {}
                row = {k: lo[k] for k in lo if k == "scenes" or k.startswith(keep)}
                out.setdefault(det, {})[ch] = {"leave_one_out": row}
        return out

    both["ablations"] = {"G": slim(effects(on_g)), "G_natural": slim(effects(natural))}
    return both


def report(both: dict, out: Path) -> None:
    (out / "g_natural.json").write_text(json.dumps(both, indent=1, sort_keys=True))
    print(f"{'variant':32s} {'F1 all on G':>12s} {'on G-natural':>13s} {'P on G':>8s} {'on G-natural':>13s}")
    for v, r in both["variants"].items():
        g, n = r.get("G", {}), r.get("G_natural", {})
        if g:
            print(
                f"{v:32s} {g['f1_all_present_pairs']:12.3f} {n['f1_all_present_pairs']:13.3f} "
                f"{g['precision']:8.3f} {n['precision']:13.3f}"
            )
    print(f"wrote {out}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", type=Path, help="an experiment folder (its cells' run folders are needed)")
    ap.add_argument("--scenes", help="only these scenes (comma-separated)")
    ap.add_argument("--poses", type=int, default=600, help="poses of each G-natural (G's: 600)")
    ap.add_argument("--out", type=Path, help="where the summary goes (default: a scratch folder)")
    ap.add_argument("--save", action="store_true", help=f"write into {SAVE.relative_to(HERE.parent)}")
    ap.add_argument(
        "--rescore",
        type=Path,
        metavar="G_CELLS",
        help="FOLDER holds a shipped cells.csv.gz of G-natural scores: write its g_natural.json again "
        "from it and G_CELLS (the experiment's cells.csv.gz), no runs needed",
    )
    a = ap.parse_args()
    if a.rescore:
        on_g = load_cells(a.rescore)
        for c in on_g:
            c["scores"] = cell_scores(c["evaluation"])
        natural = read_cell_scores(a.folder / "cells.csv.gz")
        report(figures(on_g, natural), a.folder)
        print(result_line(scenes=len({c["scene"] for c in natural}), cells=len(natural)))
        return
    out = SAVE if a.save else a.out or Path(tempfile.mkdtemp(prefix="palop-g-natural-"))
    want = set(a.scenes.split(",")) if a.scenes else None
    scenes = [d for d in sorted(a.folder.iterdir()) if d.is_dir() and (d / "G").is_dir()]
    scenes = [d for d in scenes if want is None or d.name in want]
    natural: list[dict] = []
    t0 = time.perf_counter()
    for k, d in enumerate(scenes, 1):
        got = score_scene(d, a.poses)
        natural += got
        print(f"[{k}/{len(scenes)}] {d.name}: {len(got)} cells scored on G-natural ({time.perf_counter() - t0:.0f} s)")
    names = {c["scene"] for c in natural}
    on_g = [c for c in load_cells(a.folder) if c["scene"] in names]
    for c in on_g + natural:
        c.setdefault("scores", cell_scores(c["evaluation"]))
    out.mkdir(parents=True, exist_ok=True)
    write_cell_scores(out / "cells.csv.gz", natural)
    # the figures from the file just written, as --rescore makes them again
    report(figures(on_g, read_cell_scores(out / "cells.csv.gz")), out)
    print(result_line(scenes=len(names), cells=len(natural)))


if __name__ == "__main__":
    main()
