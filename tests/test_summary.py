"""The experiment summary: every variant on every present pair, intervals from the scenes."""

import csv
import json

import pytest

from palop.experiments.summary import cell_scores, summarize, write_summary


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


def test_retrain_final_scores_models_trained_on_all_of_t(tmp_path):
    """`retrain_final`: every pair retrained on the whole T after the run; the agent's models kept."""
    pytest.importorskip("torch")
    from palop.config import AgentConfig, EnvConfig, RunConfig
    from palop.learn import Dataset
    from palop.pipeline import run_scene

    cfg = RunConfig(env=EnvConfig("grid", "grid_0"), agent=AgentConfig(iterations=400))
    r = run_scene(cfg, tmp_path / "cell", gt_poses=60, retrain_final=True)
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
