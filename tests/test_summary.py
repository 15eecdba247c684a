"""The experiment summary: every variant on every present pair, intervals from the scenes."""

import csv
import json

import importlib.util
from pathlib import Path

import pytest

from typer.testing import CliRunner

from palop.cli import app
from palop.errors import ConfigError
from palop.experiments.summary import (
    cell_scores,
    compare,
    compare_experiments,
    load_cells,
    pair_gap,
    render_results,
    summarize,
    write_summary,
)


_spec = importlib.util.spec_from_file_location("tables", Path(__file__).parents[1] / "scripts/tables.py")
readme_tables = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(readme_tables)
README_BEGIN, README_END = readme_tables.RESULTS
RUNS_BEGIN, RUNS_END = readme_tables.RUNS


def _ev(rows):
    return {"pairs": {k: dict(G=g, G_pos=g // 2, T=t, precision=p, recall=r, f1=f) for k, (g, t, p, r, f) in rows.items()}}


def test_an_unlearned_pair_counts_zero_on_all_present_pairs():
    ev = _ev({"cup:dirty": (100, 80, 0.9, 0.8, 0.85), "mug:dirty": (100, 0, None, None, None),
              "pan:dirty": (0, 0, None, None, None)})  # pan: not in the scene's G, not present
    s = cell_scores(ev)
    assert s["present"] == 2 and s["learned"] == 1 and s["coverage"] == 0.5
    assert s["f1_learned_pairs"] == pytest.approx(0.85) and s["precision"] == pytest.approx(0.9)
    assert s["f1_all_present_pairs"] == pytest.approx(0.425) and s["recall_all_present_pairs"] == pytest.approx(0.4)


def test_seeds_average_within_a_scene_and_scenes_give_the_interval(tmp_path):
    cells = []
    for i, sc in enumerate(["kitchen_20", "kitchen_21", "kitchen_22"]):
        for seed in (0, 1, 2):
            f = 0.5 + 0.1 * i + 0.01 * seed
            cells.append({"scene": sc, "seed": seed, "variant": "gtd",
                          "evaluation": _ev({"cup:dirty": (50, 10, f, f, f), "mug:filled": (50, 0, None, None, None)})})
    out = write_summary(tmp_path, cells)
    g = out["variants"]["gtd"]
    assert (g["scenes"], g["seeds"], g["cells"]) == (3, 3, 9)
    assert g["f1_learned_pairs"] == pytest.approx(0.61) and g["coverage"] == pytest.approx(0.5)
    lo, hi = g["f1_learned_pairs_ci95"]
    assert 0.5 <= lo < 0.61 < hi <= 0.72
    assert json.loads((tmp_path / "summary.json").read_text())["variants"]["gtd"]["cells"] == 9
    rows = list(csv.DictReader(open(tmp_path / "cells.csv")))
    assert len(rows) == 18 and rows[0].keys() >= {"scene", "seed", "variant", "pair", "G", "T", "T_trained", "f1"}
    assert summarize(cells[:1])["gtd"]["f1_learned_pairs_ci95"] is None  # one scene: no interval


def _cells(agent_f1, offline_f1):
    cells = []
    for i, sc in enumerate(["kitchen_20", "bathroom_20"]):
        for seed in (0, 1):
            cells.append({"scene": sc, "seed": seed, "variant": "gtd", "evaluation": _ev(
                {"cup:dirty": (50, 10, agent_f1[i], agent_f1[i], agent_f1[i]), "mug:filled": (50, 0, None, None, None)})})
        cells.append({"scene": sc, "seed": 0, "variant": "offline", "evaluation": _ev(
            {"cup:dirty": (50, 10, offline_f1[i], offline_f1[i], offline_f1[i]),
             "mug:filled": (50, 10, offline_f1[i], offline_f1[i], offline_f1[i])})})
    return cells


def test_by_property_and_the_paired_difference_from_the_offline_baseline():
    cells = _cells([0.8, 0.6], [0.9, 0.5])
    for c in cells:
        c["scores"] = cell_scores(c["evaluation"])
    g = summarize(cells)["gtd"]
    assert g["by_property"]["dirty"]["f1_learned_pairs"] == pytest.approx(0.7)
    assert g["by_property"]["filled"]["coverage"] == 0.0 and g["by_property"]["filled"]["precision"] is None
    d = compare(cells, "gtd", "offline")
    # F1 over both present pairs: gtd (0.8 + 0)/2, (0.6 + 0)/2 against offline 0.9, 0.5
    assert d["scenes"] == 2 and d["f1_all_present_pairs"] == pytest.approx(((0.4 - 0.9) + (0.3 - 0.5)) / 2)
    assert d["f1_learned_pairs_at_least_as_good"] == 1  # bathroom: 0.6 >= 0.5; kitchen: 0.8 < 0.9
    assert compare(cells, "nd", "offline") is None


def test_the_results_tables_and_the_readme_block(tmp_path):
    s = write_summary(tmp_path, _cells([0.8, 0.6], [0.9, 0.5]))
    md = render_results(s, {"weighted": {"dirty": dict(precision_gtd=0.89, recall_gtd=0.74, precision_nd=0.84, recall_nd=0.68)}})
    assert "| GTD (ground-truth detector) | 2 x 2 | 0.50 [0.50, 0.50] | 0.35 [0.30, 0.40] |" in md
    assert "| offline baseline | 2 x 1 |" in md and "0.81 / 0.84" in md  # the paper's baseline beside it
    assert "| dirty | 0.70 / 0.70 |" in md and "0.89 / 0.74" in md and "-0.35 [-0.50, -0.20] (0/2)" in md
    # pooled as the paper's Table 2: gtd's 4 learned (scene, seed) entries of cup:dirty, beside the paper's
    pooled = md.split("pooled as the paper's Table 2")[1]
    assert "| dirty | 0.70 / 0.70 (4) | 0.70 / 0.70 (2) | 0.89 / 0.74 | 0.84 / 0.68 |" in pooled
    assert "| filled | - | 0.70 / 0.70 (2) | - | - |" in pooled
    text = f"# title\n{README_BEGIN} x -->\nold table\n{README_END}\nafter\n"
    new = readme_tables.replace_block(text, md, README_BEGIN, README_END)
    assert new.startswith(f"# title\n{README_BEGIN} x -->\n| variant") and new.endswith(f"{README_END}\nafter\n")
    assert "old table" not in new
    with pytest.raises(SystemExit, match="R.md: no block"):
        readme_tables.replace_block("# no markers\n", md, README_BEGIN, README_END, "R.md")


def test_the_pair_gap_splits_the_loss_to_the_baseline_by_pair_property_and_learning():
    cells = _cells([0.8, 0.6], [0.9, 0.5])
    cells[0]["evaluation"]["pairs"]["cup:dirty"]["G_objects"] = 2
    r = pair_gap(cells)
    # kitchen: cup 50 x (0.9 - 0.8), mug unlearned 50 x 0.9; bathroom: cup 50 x (0.5 - 0.6), mug 50 x 0.5
    assert (r["scenes"], r["pairs"]) == (2, 4) and r["gap"] == pytest.approx(70 / 200)
    assert r["unlearned"] == pytest.approx(1.0)  # the learned pairs' losses cancel out
    assert (r["rows"][0]["scene"], r["rows"][0]["pair"]) == ("kitchen_20", "mug:filled")
    assert r["rows"][0]["share"] == pytest.approx(45 / 70) and r["rows"][0]["learned"] == 0
    assert r["by_property"]["filled"]["share"] == pytest.approx(1.0) and r["by_property"]["dirty"]["share"] == pytest.approx(0.0)
    assert r["by_pair"]["cup:dirty"]["G_share"] == pytest.approx(0.5)
    assert r["by_objects"]["2"]["rows"] == 1 and r["by_objects"]["unknown"]["rows"] == 3
    seed1 = next(c for c in cells if (c["scene"], c["seed"], c["variant"]) == ("kitchen_20", 1, "gtd"))
    seed1["evaluation"]["pairs"]["mug:filled"].update(precision=0.7, recall=0.7, f1=0.7)  # one seed of two learns it
    r = pair_gap(cells)
    # kitchen mug: mean F1 0.35, loss 50 x 0.55, of it 50 x 0.9 / 2 from the seed that did not learn it
    assert r["gap"] == pytest.approx(52.5 / 200) and r["unlearned"] == pytest.approx((22.5 + 25) / 52.5)
    assert r["rows"][0]["learned"] == 1 and r["rows"][0]["precision"] == pytest.approx(0.7)
    assert pair_gap(cells, "nd")["pairs"] == 0


def test_experiment_gap_command_takes_the_baseline_from_another_source(tmp_path):
    cells = _cells([0.8, 0.6], [0.9, 0.5])
    _write_folder(tmp_path / "agent", [c for c in cells if c["variant"] == "gtd"])
    _write_folder(tmp_path / "base", [c for c in cells if c["variant"] == "offline"])
    r = CliRunner().invoke(app, ["experiment", "gap", str(tmp_path / "agent")])
    assert r.exit_code == 1 and "no scene has both 'gtd' and 'offline'" in r.output
    out = tmp_path / "gap.json"
    r = CliRunner().invoke(app, ["experiment", "gap", str(tmp_path / "agent"), str(tmp_path / "base"), "--json", str(out)])
    assert r.exit_code == 0, r.output
    assert "2 scenes, 4 (scene, pair): F1 gap +0.350" in r.output and "100% of it from seeds that did not learn" in r.output
    assert "| kitchen_20 | mug:filled | 50 | 0/2 | 0.000 | 0.900 | - | 0.900 | 0.64 |" in r.output
    assert json.loads(out.read_text())["by_property"]["filled"]["share"] == pytest.approx(1.0)


def _write_folder(root, cells):
    for c in cells:
        key = f"{c['scene']}/" + ("offline" if c["variant"] == "offline" else f"gtd-{c['seed']}")
        d = root / key
        ev_dir = d if c["variant"] == "offline" else d / "run"
        ev_dir.mkdir(parents=True)
        (ev_dir / "evaluation.json").write_text(json.dumps({**c["evaluation"], "variant": c["variant"]}))
        kind = "baseline" if c["variant"] == "offline" else "agent"
        cell = {"kind": kind, "scene": c["scene"], "variant": c["variant"], "seed": c["seed"]}
        # the recorded path is where the folder was made: moved since, the evaluation beside it is read
        done = {"cell": cell, "evaluation": "/gone/evaluation.json"}
        if "seconds" in c:
            done["seconds"] = {"agent": c["seconds"] - 1, "total": c["seconds"]}
        (d / "done.json").write_text(json.dumps(done))


def test_each_cells_seconds_go_from_its_done_json_to_cells_csv_and_the_summarys_medians(tmp_path):
    root = tmp_path / "exp"
    cells = _cells([0.8, 0.6], [0.9, 0.5])
    for k, c in enumerate(cells):
        c["seconds"] = 100.0 + k
    _write_folder(root, cells)
    s = write_summary(root, load_cells(root))
    assert s["variants"]["gtd"]["seconds"] == {"cells": 4, "median": 102.0, "total": 100 + 101 + 103 + 104.0}
    back = {(c["scene"], c["seed"], c["variant"]): c["seconds"] for c in load_cells(root / "cells.csv")}
    assert back == {(c["scene"], c["seed"], c["variant"]): c["seconds"] for c in cells}
    (tmp_path / "again").mkdir()
    assert write_summary(tmp_path / "again", load_cells(root / "cells.csv"))["variants"] == s["variants"]


def test_experiment_summary_command_rescores_a_folder(tmp_path):
    root = tmp_path / "exp"
    _write_folder(root, _cells([0.8, 0.6], [0.9, 0.5]))
    assert len(load_cells(root)) == 6
    r = CliRunner().invoke(app, ["experiment", "summary", str(root)])
    assert r.exit_code == 0, r.output
    assert json.loads((root / "summary.json").read_text())["variants"]["gtd"]["cells"] == 4
    assert "| GTD (ground-truth detector) | 2 x 2 |" in r.output
    r = CliRunner().invoke(app, ["experiment", "summary", str(tmp_path / "none")])
    assert r.exit_code == 1 and "not an experiment folder" in r.output


def test_the_runs_table_puts_protocol_runs_side_by_side_from_their_summaries(tmp_path):
    """`palop experiment runs`: one row a run, named by its folder, each figure its summary's; a run
    without ND shows dashes; the README block between the runs-table markers is rewritten, and a
    missing file or one that is not JSON is a clear error."""
    a, b = tmp_path / "run-a", tmp_path / "run-b"
    _write_folder(a, _cells([0.8, 0.6], [0.9, 0.5]))
    _write_folder(b, _cells([0.7, 0.7], [0.9, 0.5]))
    for root in (a, b):
        write_summary(root, load_cells(root))
    sa = json.loads((a / "summary.json").read_text())
    r = CliRunner().invoke(app, ["experiment", "runs", str(a / "summary.json"), str(b)])
    assert r.exit_code == 0, r.output
    text = readme_tables.replace_block(f"before\n{RUNS_BEGIN} x -->\nold\n{RUNS_END}\nafter\n", r.output, RUNS_BEGIN, RUNS_END)
    assert "old" not in text and text.startswith("before\n") and text.endswith(f"{RUNS_END}\nafter\n")
    rows = [ln for ln in text.splitlines() if ln.startswith("| run-")]
    assert [ln.split(" | ")[0] for ln in rows] == ["| run-a", "| run-b"]
    g, o = sa["variants"]["gtd"], sa["variants"]["offline"]
    d = sa["against_offline"]["gtd"]["f1_all_present_pairs"]
    assert rows[0] == (
        f"| run-a | 2 x 2 | {g['coverage']:.2f} | {g['f1_all_present_pairs']:.2f} | {g['precision']:.2f} | "
        f"{g['recall']:.2f} | {d:+.2f} | - | - | - | {o['f1_all_present_pairs']:.2f} |"
    )
    assert rows[0] != rows[1]
    r = CliRunner().invoke(app, ["experiment", "runs", str(tmp_path / "none.json")])
    assert r.exit_code == 1 and "none.json: no such file" in r.output
    (tmp_path / "bad.json").write_text("{")
    r = CliRunner().invoke(app, ["experiment", "runs", str(tmp_path / "bad.json")])
    assert r.exit_code == 1 and "bad.json: not JSON" in r.output
    with pytest.raises(SystemExit, match="no block"):
        readme_tables.replace_block("# none\n", "x", RUNS_BEGIN, RUNS_END, "R.md")


def test_retrain_final_scores_models_trained_on_all_of_t(tmp_path):
    """`retrain_final`: every pair retrained on the whole T after the run; the agent's models kept."""
    pytest.importorskip("torch")
    from palop.config import AgentConfig, EnvConfig, RunConfig
    from palop.learn import Dataset
    from palop.pipeline import run_scene

    from palop.config import GroundTruthConfig, TrainConfig

    cfg = RunConfig(env=EnvConfig("grid", "grid_0"), agent=AgentConfig.short(iterations=400),
                    train=TrainConfig(retrain_final=True), groundtruth=GroundTruthConfig(poses=60))
    r = run_scene(cfg, tmp_path / "cell")
    run = r["run"]
    assert (run / "models-agent").is_dir() and any((run / "models-agent").glob("*.pt"))
    ds = Dataset(run)
    counts = ds.counts()
    ds.close()
    for key, row in r["evaluation"]["pairs"].items():
        if row["precision"] is None:
            continue
        t, p = key.split(":")
        assert row["T_trained"] == counts.get((t, p, True), 0) + counts.get((t, p, False), 0), key
    ds = Dataset(run)
    for key, row in r["evaluation"]["pairs"].items():  # how many objects of the type each side is of
        t, p = key.split(":")
        assert row["T_objects"] == len({x.const for x in ds.samples(t, p)}) and row["G_objects"] >= 1, key
    ds.close()


def test_the_table_counts_the_t_the_scored_models_were_trained_on():
    from palop.evaluate.metrics import aggregate_scenes

    a = {"pairs": {"mirror:dirty": dict(G=40, T=295, T_trained=111, precision=0.9, recall=0.8, f1=0.85)}}
    b = {"pairs": {"mirror:dirty": dict(G=30, T=20, T_trained=0, precision=None, recall=None, f1=None)}}
    row = aggregate_scenes([a, b])["pairs"]["mirror:dirty"]
    assert (row["G"], row["T"], row["T_final"], row["scenes"]) == (40, 111, 315, 1)


def test_experiment_compare_pairs_cells_by_scene_and_seed(tmp_path):
    _write_folder(tmp_path / "a", _cells([0.8, 0.6], [0.9, 0.5]))
    _write_folder(tmp_path / "b", _cells([0.7, 0.7], [0.9, 0.5]))
    r = CliRunner().invoke(app, ["experiment", "compare", str(tmp_path / "a"), str(tmp_path / "b"),
                                 "--json", str(tmp_path / "c.json")])
    assert r.exit_code == 0, r.output
    m = json.loads((tmp_path / "c.json").read_text())["metrics"]["f1_learned_pairs"]
    assert (m["higher"], m["lower"], m["equal"]) == (2, 2, 0) and m["median_diff"] == pytest.approx(0.0)
    assert "| f1_learned_pairs | 0.700 | 0.700 | +0.000 | 2 / 2 / 0 |" in r.output
    r = CliRunner().invoke(app, ["experiment", "compare", str(tmp_path / "a"), str(tmp_path / "b"), "--variant", "nd"])
    assert r.exit_code == 1 and "no (scene, seed) of variant 'nd' in common" in r.output
    renamed = [{**c, "variant": "palop-unsure-gtd" if c["variant"] == "gtd" else c["variant"]}
               for c in _cells([0.8, 0.6], [0.9, 0.5])]
    _write_folder(tmp_path / "u", renamed)  # a method file's variant, against the other's gtd
    r = CliRunner().invoke(app, ["experiment", "compare", str(tmp_path / "u"), str(tmp_path / "b"),
                                 "--variant", "palop-unsure-gtd", "--against", "gtd"])
    assert r.exit_code == 0, r.output
    assert "palop-unsure-gtd against gtd, 4 (scene, seed) pairs" in r.output
    assert "| f1_learned_pairs | 0.700 | 0.700 | +0.000 | 2 / 2 / 0 |" in r.output


def test_a_shipped_cells_csv_scores_and_compares_as_its_folder_did(tmp_path):
    """Results shipped without their runs (docs/results/*/cells.csv) read back to the same scores, and
    compare against a fresh experiment's folder; a bad row names its file and line."""
    root = tmp_path / "exp"
    cells = _cells([0.8, 0.6], [0.9, 0.5])
    _write_folder(root, cells)
    s = write_summary(root, load_cells(root))
    shipped = tmp_path / "shipped"
    shipped.mkdir()
    (shipped / "side-cells.csv").write_text((root / "cells.csv").read_text())
    back = load_cells(shipped / "side-cells.csv")
    assert len(back) == 6
    assert summarize([{**c, "scores": cell_scores(c["evaluation"])} for c in back]) == s["variants"]
    (shipped / "cells.csv").write_text((root / "cells.csv").read_text())
    assert len(load_cells(shipped)) == 6  # a folder with a cells.csv and no runs
    r = CliRunner().invoke(app, ["experiment", "compare", str(root), str(shipped / "side-cells.csv")])
    assert r.exit_code == 0, r.output
    assert "4 (scene, seed) pairs" in r.output and "| f1_learned_pairs | 0.700 | 0.700 | +0.000 | 0 / 0 / 4 |" in r.output
    r = CliRunner().invoke(app, ["experiment", "summary", str(shipped / "side-cells.csv")])
    assert r.exit_code == 1 and "give the folder it is in" in r.output
    bad = tmp_path / "bad.csv"
    lines = (root / "cells.csv").read_text().splitlines()
    bad.write_text("\n".join(lines[:2] + [lines[2].replace(",0,gtd,", ",zero,gtd,", 1)] + lines[3:]) + "\n")
    with pytest.raises(ConfigError, match=r"bad\.csv:3: invalid literal"):
        load_cells(bad)
    rows = list(csv.DictReader(open(root / "cells.csv")))
    assert rows[0]["G_objects"] == "" and "T_objects" in rows[0]  # columns of later evaluations: empty here
    old = tmp_path / "old.csv"  # a cells.csv from before those columns still reads
    old.write_text("\n".join(",".join(x.split(",")[:11]) for x in lines) + "\n")
    assert summarize([{**c, "scores": cell_scores(c["evaluation"])} for c in load_cells(old)]) == s["variants"]
    (tmp_path / "other.csv").write_text("a,b\n1,2\n")
    with pytest.raises(ConfigError, match=r"other\.csv:1: not a palop cells\.csv"):
        load_cells(tmp_path / "other.csv")
    import gzip

    packed = tmp_path / "packed"
    packed.mkdir()
    (packed / "cells.csv.gz").write_bytes(gzip.compress((root / "cells.csv").read_bytes(), mtime=0))
    for where in (packed / "cells.csv.gz", packed):  # compressed, as a file or in its folder
        assert summarize([{**c, "scores": cell_scores(c["evaluation"])} for c in load_cells(where)]) == s["variants"]
    assert write_summary(packed, load_cells(packed))["variants"] == s["variants"]  # rescored where it is shipped:
    assert not (packed / "cells.csv").exists() and len(load_cells(packed / "cells.csv.gz")) == 6  # kept compressed
    (tmp_path / "cut.csv.gz").write_bytes((packed / "cells.csv.gz").read_bytes()[:40])
    with pytest.raises(ConfigError, match=r"cut\.csv\.gz: not a readable cells\.csv\.gz"):
        load_cells(tmp_path / "cut.csv.gz")


def test_cells_csv_keeps_each_pairs_counts_and_reads_back_the_same_scores_bit_for_bit(tmp_path):
    """An evaluation's rows carry their counts on G (pair_metrics): cells.csv keeps tp and fp, and
    reading computes P, R and F1 with the evaluation's formula, the same floats to the last bit; cells
    whose evaluations have no counts are written with the scores themselves; counts that cannot be
    name the file and line."""
    import random

    from palop.evaluate.metrics import pair_metrics

    rng = random.Random(3)
    cells = []
    for sc in ("kitchen_20", "bathroom_21"):
        pairs = {}
        for k in ("bowl:dirty", "cup:dirty", "mug:filled", "pan:dirty"):  # sorted, as an evaluation lists them
            truth = [rng.random() < 0.4 for _ in range(rng.randrange(1, 90))]
            prob = [rng.random() if rng.random() < 0.5 else float(t) for t in truth]
            pairs[k] = {"G": len(truth), "G_pos": sum(truth), "T": 40, "T_trained": 40, **pair_metrics(truth, prob)}
        pairs["sofa:dirty"] = {"G": 12, "G_pos": 5, "T": 0, "precision": None, "recall": None, "f1": None}
        cells.append({"scene": sc, "seed": 0, "variant": "gtd", "evaluation": {"pairs": pairs}})
    s = write_summary(tmp_path, cells)
    header = (tmp_path / "cells.csv").read_text().splitlines()[0].split(",")
    assert "tp" in header and "fp" in header and "precision" not in header and "f1" not in header
    back = {c["scene"]: c["evaluation"]["pairs"] for c in load_cells(tmp_path / "cells.csv")}
    for c in cells:
        for k, r in c["evaluation"]["pairs"].items():
            for m in ("precision", "recall", "f1"):
                assert repr(back[c["scene"]][k][m]) == repr(r[m]), (c["scene"], k, m)
    (tmp_path / "again").mkdir()
    (tmp_path / "mixed").mkdir()
    assert write_summary(tmp_path / "again", load_cells(tmp_path / "cells.csv"))["variants"] == s["variants"]
    old = [{**c, "evaluation": _ev({"cup:dirty": (50, 10, 0.5, 0.5, 0.5)})} for c in cells[:1]]
    write_summary(tmp_path / "mixed", cells + [{**old[0], "scene": "bedroom_20"}])  # one without counts: scores
    assert "precision" in (tmp_path / "mixed" / "cells.csv").read_text().splitlines()[0]
    assert len(load_cells(tmp_path / "mixed" / "cells.csv")) == 3
    lines = (tmp_path / "cells.csv").read_text().splitlines()
    g, pos, tp = (int(lines[1].split(",")[i]) for i in (4, 5, 8))
    bad = lines[1].split(",")
    bad[8] = str(pos + 1)  # more true positives than positives
    (tmp_path / "bad.csv").write_text("\n".join([lines[0], lines[1], ",".join(bad)]) + "\n")
    with pytest.raises(ConfigError, match=r"bad\.csv:3: tp .* do not fit G"):
        load_cells(tmp_path / "bad.csv")


def test_a_protocol_run_in_parts_is_summarized_with_the_shipped_cells(tmp_path):
    """`summary FOLDER --with CSV`: GTD and the baseline shipped as a cells.csv, ND run later in the
    folder; one summary over both, the folder's own cells winning over the copy's."""
    first = tmp_path / "first"
    _write_folder(first, _cells([0.8, 0.6], [0.9, 0.5]))
    write_summary(first, load_cells(first))
    later = tmp_path / "later"
    nd = [{"scene": "kitchen_20", "seed": 0, "variant": "nd", "evaluation": _ev({"cup:dirty": (50, 10, 0.7, 0.7, 0.7)})}]
    gtd_again = [{"scene": "kitchen_20", "seed": 0, "variant": "gtd", "evaluation": _ev({"cup:dirty": (50, 10, 0.1, 0.1, 0.1)})}]
    for c in nd + gtd_again:
        key = f"{c['scene']}/{c['variant']}-{c['seed']}"
        (later / key / "run").mkdir(parents=True)
        (later / key / "run" / "evaluation.json").write_text(json.dumps({**c["evaluation"], "variant": c["variant"]}))
        cell = {"kind": "agent", "scene": c["scene"], "variant": c["variant"], "seed": c["seed"]}
        (later / key / "done.json").write_text(json.dumps({"cell": cell, "evaluation": "/gone"}))
    r = CliRunner().invoke(app, ["experiment", "summary", str(later), "--with", str(first / "cells.csv")])
    assert r.exit_code == 0, r.output
    assert "5 cells the folder has not" in r.output  # 6 shipped, kitchen_20 gtd-0 is the folder's
    s = json.loads((later / "summary.json").read_text())
    assert {v: s["variants"][v]["cells"] for v in s["variants"]} == {"gtd": 4, "nd": 1, "offline": 2}
    assert "per_cell" not in s  # the per-cell scores are cells.csv's, stored once
    k0 = [c for c in load_cells(later / "cells.csv") if (c["scene"], c["seed"], c["variant"]) == ("kitchen_20", 0, "gtd")]
    assert len(k0) == 1 and cell_scores(k0[0]["evaluation"])["f1_learned_pairs"] == pytest.approx(0.1)
    r = CliRunner().invoke(
        app, ["experiment", "summary", str(later), "--with", str(first / "cells.csv"), "--with-variant", "offline"]
    )
    assert r.exit_code == 0 and "2 cells the folder has not" in r.output  # the baseline's alone
    s = json.loads((later / "summary.json").read_text())
    assert {v: s["variants"][v]["cells"] for v in s["variants"]} == {"gtd": 1, "nd": 1, "offline": 2}
    # the paper's Table 2 layout over every cell summarized, the shipped ones too
    head = (later / "table.md").read_text().splitlines()[0]
    assert all(f"precision {v}" in head for v in ("ND", "GTD", "OFFLINE")) and "precision paper ND" in head
    assert (later / "table.tex").exists() and "cup" in (later / "table.csv").read_text()
    r = CliRunner().invoke(app, ["experiment", "summary", str(later), "--with", str(tmp_path / "nope.csv")])
    assert r.exit_code == 1 and "nope.csv: cannot read" in r.output


def test_the_nested_bootstrap_redraws_seeds_within_scenes_and_pairs_with_the_baseline():
    """Scenes redrawn, then each drawn scene's seeds: the interval holds the mean, is wider than the
    scenes-only one when seeds disagree, collapses to the scenes-only one when they agree; a paired
    difference redraws both sides within the same scenes."""
    import numpy as np

    from palop.evaluate.metrics import bootstrap_ci, nested_bootstrap_ci

    rng = np.random.default_rng(4)
    centre = rng.normal(0.8, 0.05, 12)
    noisy = [list(c + rng.normal(0, 0.1, 3)) for c in centre]
    lo, hi = nested_bootstrap_ci(noisy)
    flat = bootstrap_ci([float(np.mean(g)) for g in noisy])
    assert lo < np.mean([np.mean(g) for g in noisy]) < hi and hi - lo > flat[1] - flat[0]
    same = [[c, c, c] for c in centre]
    assert nested_bootstrap_ci(same) == pytest.approx(bootstrap_ci(list(centre)), abs=0.01)
    d_lo, d_hi = nested_bootstrap_ci(noisy, against=[[x - 0.1 for x in g] for g in same])
    assert d_lo < 0.1 < d_hi
    assert nested_bootstrap_ci([[0.5, 0.6]]) is None


def test_the_split_and_the_scores_over_the_pairs_every_variant_learned():
    from palop.experiments.summary import common_pairs, split_of

    assert split_of(["kitchen_20", "bedroom_29"]) == "development"
    assert split_of(["kitchen_30", "bathroom_34"]) == "heldout" and split_of(["kitchen_03"]) == "train"
    assert split_of(["kitchen_03", "kitchen_31"]) == "heldout+train" and split_of(["grid_1"]) is None
    cells = _cells([0.8, 0.6], [0.9, 0.5])
    # gtd learned cup:dirty only; offline both: the pairs every variant learned are cup:dirty's
    assert common_pairs(cells) == {"kitchen_20": {"cup:dirty"}, "bathroom_20": {"cup:dirty"}}
    for c in cells:
        c["scores"] = cell_scores(c["evaluation"])
    s = summarize(cells)
    assert s["gtd"]["split"] == "development"
    off = s["offline"]["common_pairs"]
    assert off["pairs"] == 2 and off["precision"] == pytest.approx(0.7)  # cup:dirty's (0.9 + 0.5) / 2
    assert "recall_all_present_pairs" not in off and off["precision_scenes"] == 2
    assert s["offline"]["precision"] == pytest.approx(0.7)  # over its own learned pairs: the same here
    bare = [{k: v for k, v in c.items() if k != "evaluation"} for c in cells]  # scores only (a cells.csv)
    assert "common_pairs" not in summarize(bare)["gtd"]


def test_method_detector_variants_are_titled_ordered_and_set_beside_the_papers_nd():
    from palop.experiments.summary import variant_title

    assert variant_title("palop-nd") == "palop, ND (learned detector)" and variant_title("gtd").startswith("GTD")
    assert variant_title("palop-minus-nearest-gtd") == "palop-minus-nearest, GTD (ground-truth detector)"
    assert variant_title("noisy") == "noisy"
    cells = []
    for v, f in (("paper-gtd", 0.6), ("palop-gtd", 0.8), ("palop-nd", 0.7), ("paper-nd", 0.5), ("offline", 0.9)):
        for sc in ("kitchen_30", "bedroom_31"):
            cells.append({"scene": sc, "seed": 0, "variant": v, "evaluation": _ev({"cup:dirty": (50, 10, f, f, f)})})
    out = render_results(write_summary_in_memory(cells))
    rows = [line.split(" | ")[0].lstrip("| ") for line in out.splitlines()[2:7]]
    assert rows == ["palop, GTD (ground-truth detector)", "paper, GTD (ground-truth detector)",
                    "palop, ND (learned detector)", "paper, ND (learned detector)", "offline baseline"]
    first = out.splitlines()[4]
    assert first.startswith("| palop, ND") and first.endswith("| 0.81 / 0.71 |")  # the paper's ND overall
    assert "Over the pairs every variant learned" in out and "| paper, ND (learned detector) | 2 | 0.50" in out


def write_summary_in_memory(cells):
    for c in cells:
        c["scores"] = cell_scores(c["evaluation"])
    return {"variants": summarize(cells)}


def test_the_protocols_rule_keeps_a_change_only_if_leaving_it_out_lowers_gtd_f1():
    import sys

    from palop.experiments.summary import render_ablations

    sys.path[:0] = [str(Path(__file__).resolve().parents[1] / d) for d in ("studies", "benchmarks")]
    from ablations import decisions, effects

    cells = []
    for i, sc in enumerate(["kitchen_20", "bedroom_21", "bathroom_22"]):
        for v, f in (("palop-gtd", 0.80), ("palop-minus-nearest-gtd", 0.70), ("palop-minus-rebalance-gtd", 0.82),
                     ("paper-gtd", 0.6), ("paper-plus-nearest-gtd", 0.65)):
            cells.append({"scene": sc, "seed": 0, "variant": v, "evaluation": _ev({"cup:dirty": (50, 10, f, f, f + i / 100)})})
    eff = effects(cells)
    d = decisions(eff, scenes=3)
    assert not d["final"] and d["rule"]["metric"] == "f1_all_present_pairs"
    assert d["changes"]["nearest"]["decision"] == "keep" and d["changes"]["rebalance"]["decision"] == "drop"
    table = render_ablations({"effects": eff, "decisions": d})
    assert "| keep (so far) |" in table and "| drop (so far) |" in table
    assert "| keep |" in render_ablations({"effects": eff, "decisions": decisions(eff, scenes=40)})
    assert " rule |" not in render_ablations({"effects": eff})  # older JSON: no rule column


def test_the_candidate_options_table_reads_the_compare_json_and_the_rule():
    from palop.experiments.summary import render_options

    def comp(n, a, b):
        m = {"a": a, "b": b, "mean_diff": a - b, "median_diff": a - b, "higher": 3, "lower": 1, "equal": 0}
        return {"variant": "palop-x-gtd against palop-gtd", "pairs": n, "metrics": {"f1_all_present_pairs": m}}

    out = render_options({
        "x": {"compare": comp(9, 0.87, 0.86), "metric": "f1_all_present_pairs", "scenes_required": 40},
        "y": {"compare": comp(40, 0.80, 0.86), "metric": "f1_all_present_pairs", "scenes_required": 40},
    })
    assert "| `x` (palop-x-gtd) | palop-gtd | 9 | 0.870 | 0.860 | +0.010 | 3 / 1 | joins (so far) |" in out
    assert out.rstrip().endswith("| stays out |")


def test_the_options_study_pairs_each_option_with_its_reference_by_scene(tmp_path):
    """studies/options.py: each candidate option against the method it would join, paired by scene and
    seed, the comparison `palop experiment compare --json` gives; a bad source says how to write it."""
    spec = importlib.util.spec_from_file_location("options", Path(__file__).parents[1] / "studies/options.py")
    options = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(options)
    for name, variant, f1s in (("opt", "palop-unsure-gtd", (0.7, 0.9, 0.6)), ("ref", "palop-gtd", (0.8, 0.8, 0.8))):
        (tmp_path / name).mkdir()
        cells = [
            {"scene": sc, "seed": 0, "variant": variant, "evaluation": _ev({"cup:dirty": (50, 10, f, f, f)})}
            for sc, f in zip(("kitchen_20", "bathroom_20", "bedroom_21"), f1s)
        ]
        write_summary(tmp_path / name, cells)
    out = tmp_path / "options.json"
    args = ["--option", "observe-unsure", f"{tmp_path / 'opt'}:palop-unsure-gtd", f"{tmp_path / 'ref' / 'cells.csv'}:palop-gtd"]
    assert options.main(args + ["--out", str(out)]) == 0
    got = json.loads(out.read_text())["observe-unsure"]
    assert got["metric"] == "f1_all_present_pairs" and got["scenes_required"] == 40
    assert got["compare"] == compare_experiments(
        load_cells(tmp_path / "opt"), load_cells(tmp_path / "ref"), "palop-unsure-gtd", "palop-gtd"
    )
    m = got["compare"]["metrics"]["f1_all_present_pairs"]
    assert got["compare"]["pairs"] == 3 and (m["higher"], m["lower"]) == (1, 2)
    assert m["mean_diff"] == pytest.approx((0.7 + 0.9 + 0.6) / 3 - 0.8)
    assert options.main(["--option", "x", str(tmp_path / "opt"), f"{tmp_path / 'ref'}:palop-gtd", "--out", str(out)]) == 2
    assert options.main(["--option", "x", f"{tmp_path / 'opt'}:nope", f"{tmp_path / 'ref'}:palop-gtd", "--out", str(out)]) == 2


FINAL_VARIANTS = ("paper-gtd", "paper-nd", "palop-gtd", "palop-nd", "offline")


def _final_problems(summary: dict, cells: list[dict]) -> list[str]:
    """What docs/results/final/summary.json (with its cells.csv) lacks of the protocol's item 6."""
    gaps = []
    if summary.get("split") != "heldout":
        gaps.append(f"split {summary.get('split')!r}")
    for v in FINAL_VARIANTS:
        r = summary["variants"].get(v)
        if r is None:
            gaps.append(f"{v}: missing")
            continue
        if r.get("split") != "heldout" or (r.get("scenes"), r.get("seeds"), r.get("cells")) != (20, 3, 60):
            gaps.append(f"{v}: {r.get('split')} {r.get('scenes')} scenes x {r.get('seeds')} seeds, {r.get('cells')} cells")
        for m in ("coverage", "f1_all_present_pairs", "precision", "recall"):
            if r.get(m) is None or len(r.get(f"{m}_ci95") or ()) != 2:
                gaps.append(f"{v}: {m} or its interval")
        if sorted(r.get("per_seed", {})) != ["0", "1", "2"]:
            gaps.append(f"{v}: per-seed values")
        if not r.get("by_property") or not summary["pooled_by_property"].get(v):
            gaps.append(f"{v}: per-property figures (scene means and pooled)")
        common = r.get("common_pairs") or {}
        if not common.get("pairs") or common.get("precision") is None or common.get("recall") is None:
            gaps.append(f"{v}: P / R over the pairs every variant learned")
        if v != "offline" and v not in summary["against_offline"]:
            gaps.append(f"{v}: its difference from the baseline")
    timed = [c for c in cells if c.get("seconds") is not None]
    if len(cells) != 300 or len(timed) != len(cells):
        gaps.append(f"{len(cells)} cells, {len(timed)} with their seconds")
    return gaps


def _test_run_cells() -> list[dict]:
    """Cells shaped as the test run's: 20 held-out layouts, paper and palop with GTD and ND, seeds
    0-2, the baseline with three G-train draws, each pair scored, each cell's seconds."""
    import random

    from palop.evaluate.metrics import pair_metrics
    from palop.sim import heldout_names

    rng = random.Random(0)
    cells = []
    for sc in heldout_names(5):
        for v in FINAL_VARIANTS:
            for seed in (0, 1, 2):
                pairs = {}
                for k in ("bowl:dirty", "cup:dirty", "cup:filled", "laptop:is_open"):
                    if v.endswith("nd") and rng.random() < 0.2:  # a pair ND did not learn
                        pairs[k] = {"G": 40, "G_pos": 20, "T": 0, "precision": None, "recall": None, "f1": None}
                        continue
                    truth = [rng.random() < 0.5 for _ in range(40)]
                    prob = [float(t) if rng.random() < 0.8 else rng.random() for t in truth]
                    pairs[k] = {"G": 40, "G_pos": sum(truth), "T": 50, "T_trained": 50, **pair_metrics(truth, prob)}
                cells.append({"scene": sc, "seed": seed, "variant": v, "evaluation": {"pairs": pairs}, "seconds": 90.0 + seed})
    return cells


def test_a_test_run_shaped_experiment_gives_everything_the_protocol_reports(tmp_path):
    """The final summary's contract (protocol item 6), on an experiment shaped as the test run: 20
    held-out layouts, paper and palop with GTD and ND, seeds 0-2, the baseline with three G-train
    draws, each pair kept as counts, each cell's seconds: summary.json and cells.csv hold every
    figure the protocol reports (and cells.csv gives the cells back with their seconds)."""
    cells = _test_run_cells()
    summary = write_summary(tmp_path, cells)
    assert _final_problems(summary, cells) == []
    back = load_cells(tmp_path / "cells.csv")
    assert _final_problems(json.loads((tmp_path / "summary.json").read_text()), back) == []
    # the baseline's interval redraws its G-train draws within each scene, not the scenes alone
    off = summary["variants"]["offline"]
    assert off["f1_all_present_pairs_ci95"] != off["f1_all_present_pairs_ci95_scenes"]
    assert _final_problems({**summary, "split": "development"}, back[:-1]) == ["split 'development'", "299 cells, 299 with their seconds"]


def test_the_shipped_final_run_gives_everything_the_protocol_reports():
    """docs/results/final/summary.json, once the test run has shipped it: the same contract."""
    final = Path(__file__).parents[1] / "docs/results/final"
    if not (final / "summary.json").exists():
        pytest.skip("the test run has not been shipped yet (docs/results/final/protocol.md)")
    summary = json.loads((final / "summary.json").read_text())
    cells = load_cells(final)
    assert _final_problems(summary, cells) == []
    # the registered targets the results page shows are what studies/targets.py reads from them
    shipped = json.loads((final / "targets.json").read_text())
    assert shipped == json.loads(json.dumps(_targets_study().read_targets(summary, cells)))


def _targets_study():
    spec = importlib.util.spec_from_file_location("targets", Path(__file__).parents[1] / "studies/targets.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_targets_study_reads_each_registered_target_from_the_test_run(tmp_path):
    """studies/targets.py on a test-run-shaped experiment: each target's value is summary.json's
    figure (the relative one, the ratio of palop's GTD F1 to the baseline's, read as the paired
    margin palop - 0.95 x offline), met exactly where it reaches its figure, within noise exactly
    where its interval straddles the figure; the JSON and the RESULT line say the same."""
    import numpy as np

    targets = _targets_study()
    cells = _test_run_cells()
    summary = write_summary(tmp_path, cells)
    r = targets.read_targets(summary, load_cells(tmp_path))
    assert [(t["variant"], t["metric"]) for t in r["targets"]] == [(v, m) for v, m, _, _ in targets.TARGETS]
    for t in r["targets"]:
        if t["reads"] == "value":
            assert t["value"] == summary["variants"][t["variant"]][t["metric"]]
            assert t["met"] == (t["value"] >= t["figure"])
            point = t["figure"]
        else:  # by hand: scene means, then palop - 0.95 x offline
            def means(v):
                return np.array([
                    np.mean([cell_scores(c["evaluation"])["f1_all_present_pairs"] for c in cells if c["variant"] == v and c["scene"] == sc])
                    for sc in sorted({c["scene"] for c in cells})
                ])
            a, b = means("palop-gtd"), means("offline")
            assert t["margin"] == pytest.approx(a.mean() - 0.95 * b.mean())
            assert t["value"] == pytest.approx(a.mean() / b.mean())
            assert t["met"] == (t["margin"] >= 0) == (t["value"] >= 0.95)
            assert t["ci95"][0] < t["margin"] < t["ci95"][1]
            point = 0.0
        assert t["within_noise"] == (t["ci95"][0] < point < t["ci95"][1])
    assert r["met"] == sum(t["met"] for t in r["targets"]) and r["of"] == 6
    assert r["aim"]["difference"] == summary["against_offline"]["palop-gtd"]["f1_all_present_pairs"]
    assert targets._verdict(0.9, 0.9, [0.85, 0.95]) == {"met": True, "within_noise": True}
    assert targets._verdict(0.89, 0.9, [0.91, 0.95]) == {"met": False, "within_noise": False}
    # the CLI: the table, the JSON and the RESULT line; a folder without summary.json is refused
    out = tmp_path / "t.json"
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert targets.main([str(tmp_path), "--out", str(out)]) == 0
    assert json.loads(out.read_text()) == json.loads(json.dumps(r))
    assert buf.getvalue().splitlines()[-1] == f"RESULT met={r['met']} of=6 within_noise={r['within_noise']}"
    assert buf.getvalue().count("\n| ") == 7  # a row a target and the aim
    # the results page's targets block is drawn from that JSON by scripts/tables.py
    (tmp_path / "docs/results/final").mkdir(parents=True)
    (tmp_path / "docs/results/final/targets.json").write_text(out.read_text())
    page = f"# r\n{readme_tables.TARGETS[0]} from docs/results/final/targets.json -->\nold\n{readme_tables.TARGETS[1]}\n"
    import unittest.mock

    with unittest.mock.patch.object(readme_tables, "ROOT", tmp_path):
        drawn = readme_tables.render_targets(page)
    assert drawn.split("\n", 2)[2] == targets.render(r) + readme_tables.TARGETS[1] + "\n"
    assert readme_tables.render_targets("# no block\n") == "# no block\n"
    (tmp_path / "empty").mkdir()
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert targets.main([str(tmp_path / "empty")]) == 2
    assert "summary.json: not there" in err.getvalue()


def test_the_targets_study_holds_the_protocols_figures():
    """studies/targets.py's figures are the ones docs/results/final/protocol.md registered, row for
    row of its "What counts as met" table."""
    import re

    text = (Path(__file__).parents[1] / "docs/results/final/protocol.md").read_text()
    table = text.split("## What counts as met", 1)[1].split("\n\n", 2)[1]
    registered = [float(x) for row in table.splitlines()[2:] for x in re.findall(r"0\.\d\d", row.split("|")[2])]
    assert registered == [f for _, _, f, _ in _targets_study().TARGETS]


def test_the_levers_study_pairs_each_variant_with_palop_by_scene_and_seed(tmp_path):
    """studies/levers.py: the median ratio of cell seconds to palop's and the paired score
    differences; a cell held by two folders is counted once (the first folder's)."""
    import sys

    sys.path[:0] = [str(Path(__file__).resolve().parents[1] / d) for d in ("studies", "benchmarks")]
    from levers import levers, pooled

    def scores(f1, p):
        return {"coverage": 1.0, "f1_learned_pairs": f1, "f1_all_present_pairs": f1,
                "recall_all_present_pairs": f1, "precision": p, "recall": f1}

    cells = []
    for sc, (f1, drop) in {"kitchen_20": (0.8, 0.02), "bathroom_20": (0.9, 0.0)}.items():
        for seed, secs in ((0, 100.0), (1, 80.0)):
            cells.append({"scene": sc, "seed": seed, "variant": "palop-gtd", "seconds": secs, "scores": scores(f1, 0.9)})
            cells.append({"scene": sc, "seed": seed, "variant": "palop-x-gtd", "seconds": secs * 0.75,
                          "scores": scores(f1 - drop, 0.88)})
    cells.append({"scene": "bedroom_20", "seed": 0, "variant": "palop-x-gtd", "seconds": 1.0, "scores": scores(0, 0)})
    r = levers(cells)["palop-x-gtd"]
    assert r["cells"] == 4 and r["scenes"] == 2 and r["seeds"] == [0, 1]  # bedroom has no palop cell: left out
    assert r["time_ratio_median"] == pytest.approx(0.75)
    assert r["f1_all_present_pairs"]["diff"] == pytest.approx(-0.01) and r["f1_all_present_pairs"]["at_least_as_good"] == 1
    assert r["precision"]["diff"] == pytest.approx(-0.02)
    a, b = tmp_path / "a", tmp_path / "b"
    _write_folder(a, _cells([0.8, 0.6], [0.9, 0.5]))
    _write_folder(b, _cells([0.1, 0.1], [0.9, 0.5]))
    got = pooled([a, b])
    assert len(got) == 4 and all(c["variant"] == "gtd" for c in got)  # offline left out, b's repeats too
    assert {round(c["scores"]["f1_all_present_pairs"], 2) for c in got} == {0.4, 0.3}  # a's cells


def test_cell_benchmarks_paired_run_alternates_sides_and_pairs_each_before_with_its_neighbour(tmp_path):
    """benchmarks/cell.py --paired: before, after, after, before a scene; each adjacent pair's ratio;
    each side's median over the scenes of each scene's median; the F1 change; a bad SRC is refused."""
    import subprocess
    import sys
    from pathlib import Path

    bench = Path(__file__).resolve().parents[1] / "benchmarks"
    sys.path[:0] = [str(bench)]
    from cell import paired_order, paired_summary

    order = paired_order(["k", "l"], 1)
    assert order == [(s, side, 0) for s in ("k", "l") for side in ("before", "after", "after", "before")]
    secs = {"k": [100.0, 40.0, 50.0, 120.0], "l": [200.0, 60.0, 70.0, 160.0]}
    f1 = {"before": 0.8, "after": 0.79}
    cells = [
        {
            "scene": s,
            "side": side,
            "round": k,
            "seconds": {"cell": secs[s][i % 4], "agent": 1.0},
            "f1_all": f1[side] + (0.1 if s == "l" else 0.0),
            "coverage": 1.0,
        }
        for i, (s, side, k) in enumerate(order)
    ]
    s = paired_summary(cells)
    # k: before 100, 120 -> 110; after 40, 50 -> 45. l: before 200, 160 -> 180; after 60, 70 -> 65
    assert s["median_seconds"]["before"]["cell"] == (110 + 180) / 2
    assert s["median_seconds"]["after"]["cell"] == (45 + 65) / 2
    assert abs(s["cell_ratio"] - 55 / 145) < 1e-12
    assert [round(r, 4) for r in s["pair_ratios"]] == [0.4, round(50 / 120, 4), 0.3, round(70 / 160, 4)]
    assert abs(s["f1_delta"] + 0.01) < 1e-12 and s["repeat_scores_equal"]
    cells[3]["f1_all"] += 0.05  # a before cell that scored otherwise the second time
    assert not paired_summary(cells)["repeat_scores_equal"]
    bad = subprocess.run(
        [sys.executable, str(bench / "cell.py"), "--paired", str(tmp_path)], capture_output=True, text=True
    )
    assert bad.returncode != 0 and "no palop package there" in bad.stderr
