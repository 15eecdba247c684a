"""The run viewer: the data it reads, the page it writes, and the page in headless Chromium."""

import json
import re
import shutil

import pytest

from palop.agent import run_agent
from palop.agent.frames import read_frames
from palop.config import AgentConfig, EnvConfig, RunConfig
from palop.evaluate.viewer import view_data, write_view
from palop.errors import ConfigError

needs_chromium = pytest.mark.skipif(
    shutil.which("chromium") is None,
    reason="no Chromium (Debian's chromium; `bash scripts/setup-system.sh --browser` as root installs it)",
)


def _grid_run(path, record_frames=1, iterations=200):
    cfg = RunConfig(
        env=EnvConfig("grid", "grid_0"),
        agent=AgentConfig.short(iterations=iterations, record_frames=record_frames),
        classifier="none",
    )
    return run_agent(cfg, path)


@pytest.fixture(scope="module")
def grid_runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("view")
    _grid_run(root / "frames")
    _grid_run(root / "old", record_frames=0)
    return root / "frames", root / "old"


def test_frames_are_recorded_small_and_keyed_by_iteration(grid_runs):
    run, old = grid_runs
    frames = read_frames(run / "frames.sqlite")
    assert frames and frames[0]["iteration"] == 0
    its = [f["iteration"] for f in frames]
    assert its == sorted(set(its))
    assert all(f["width"] <= 128 and f["jpeg"][:2] == b"\xff\xd8" for f in frames)  # JPEG, at most 128 px wide
    assert any(d["const"] for f in frames for d in f["meta"]["dets"])  # detections joined to anchors
    assert not (old / "frames.sqlite").exists()
    assert len(read_frames(run / "frames.sqlite", limit=10)) == 10


def test_view_data_follows_the_trace(grid_runs):
    run, old = grid_runs
    d = view_data(run)
    trace = [json.loads(x) for x in (run / "trace.jsonl").read_text().splitlines()]
    acts = [t for t in trace if t.get("event") == "action"]
    assert [a["action"] for a in d["actions"]] == [t["action"] for t in acts]
    assert all(a["i1"] - a["i0"] == t["ops"] for a, t in zip(d["actions"], acts))
    assert {a["kind"] for a in d["actions"]} <= {"base", "observe", "explore_for", "train"}
    assert d["frames"] and d["map"] is not None and d["samples"]
    assert view_data(old)["frames"] == []  # a run without frames still has everything else
    assert view_data(old)["actions"]


def test_view_refuses_what_is_not_a_run(tmp_path):
    with pytest.raises(ConfigError, match="not a run directory"):
        write_view(tmp_path)


def _with_first_action(run, dst, **fields):
    """A copy of ``run`` whose first traced action has ``fields`` replaced; returns (copy, that action)."""
    shutil.copytree(run, dst)
    lines = (dst / "trace.jsonl").read_text().splitlines()
    k = next(i for i, x in enumerate(lines) if '"event": "action"' in x)
    r = {**json.loads(lines[k]), **fields}
    lines[k] = json.dumps(r)
    (dst / "trace.jsonl").write_text("\n".join(lines) + "\n")
    return dst, r


def test_run_text_is_escaped_in_the_page(grid_runs, tmp_path):
    run, _ = grid_runs
    bad, _ = _with_first_action(run, tmp_path / "bad", outcome="</script><img src=x onerror=alert(1)>")
    page = write_view(bad).read_text()
    assert "</script><img" not in page and "\\u003c/script>\\u003cimg" in page


@needs_chromium
def test_a_comment_opener_in_the_run_does_not_kill_the_viewer(grid_runs, tmp_path):
    """A trace string holding "<!--<script>" (which, unescaped, opens a script-data comment that swallows
    the page's own script) leaves the viewer running: its frame counter still moves."""
    run, _ = grid_runs
    bad, r = _with_first_action(run, tmp_path / "bad", outcome="<!--<script>")
    page = write_view(bad)
    assert "<!--<script>" not in page.read_text()
    dom = _dom(page, f"it={r['iteration']}")
    assert _field(dom, r'id="js-errors"[^>]*>(.*?)</pre>').strip() == ""
    assert f'<span id="it">{r["iteration"]}</span>' in dom and "&lt;!--&lt;script&gt;" in dom


def _dom(page, fragment=""):
    from palop.evaluate.browser import dump_dom

    return dump_dom(page, fragment, budget_ms=4000)


def _field(dom, pattern):
    m = re.search(pattern, dom, re.S)
    assert m, pattern
    return m.group(1)


@needs_chromium
def test_the_page_renders_and_scrubs_in_chromium(grid_runs, tmp_path):
    run, old = grid_runs
    page = write_view(run, tmp_path / "v.html")
    d = view_data(run)
    a = d["actions"][len(d["actions"]) // 2]
    dom = _dom(page, f"it={a['i1']}")
    assert _field(dom, r'id="js-errors"[^>]*>(.*?)</pre>').strip() == ""
    assert float(_field(dom, r'data-ready-ms="([0-9.]+)"')) > 0
    import html

    assert html.unescape(_field(dom, r'<code id="action-text"[^>]*>(.*?)</code>')) == a["action"]
    frame_its = [f["it"] for f in d["frames"]]
    want = max(i for i in frame_its if i <= a["i1"])
    assert int(_field(dom, r'id="frame"[^>]*data-iteration="(\d+)"')) == want
    assert _field(dom, r'<span id="it">(\d+)</span>') == str(a["i1"])
    # an older run without frames opens too, and says why there is no frame
    dom = _dom(write_view(old, tmp_path / "old.html"), "it=50")
    assert _field(dom, r'id="js-errors"[^>]*>(.*?)</pre>').strip() == ""
    assert "no frames recorded" in dom


@needs_chromium
def test_escaped_text_stays_text_in_chromium(grid_runs, tmp_path):
    run, _ = grid_runs
    bad, r = _with_first_action(run, tmp_path / "bad", action="(go <b id=injected>x</b>)")
    dom = _dom(write_view(bad), f"it={r['iteration']}")
    assert 'id="injected"' not in dom and "&lt;b id=injected&gt;" in dom


@needs_chromium
def test_a_screenshot_shows_the_page(learned_run, tmp_path):
    """The household run with training and evaluation: predictions on G appear; the PNG is not blank."""
    import numpy as np
    from PIL import Image

    from palop.evaluate.browser import screenshot
    from palop.evaluate.evaluation import evaluate_run

    run, gt, _ = learned_run
    if not (run / "evaluation.json").exists():
        evaluate_run(run, gt)
    page = write_view(run, tmp_path / "v.html")
    dom = _dom(page, "it=300")
    assert _field(dom, r'id="js-errors"[^>]*>(.*?)</pre>').strip() == ""
    assert "precision" in _field(dom, r'<div id="preds">(.*?)</section>')
    png = screenshot(page, tmp_path / "v.png", 1400, 1000, "it=300")
    im = np.asarray(Image.open(png).convert("L"))
    assert im.shape == (1000, 1400) and (im < 200).mean() > 0.05


@needs_chromium
def test_keys_step_through_frames_and_actions(grid_runs, tmp_path):
    run, _ = grid_runs
    page = write_view(run, tmp_path / "v.html")
    d = view_data(run)
    its = [f["it"] for f in d["frames"]]
    start = its[20]
    dom = _dom(page, f"it={start}&keys=ArrowRight,ArrowRight,S-ArrowRight,ArrowLeft")
    assert _field(dom, r'<span id="it">(\d+)</span>') == str(its[20 + 2 + 10 - 1])
    a = d["actions"][3]
    dom = _dom(page, f"it={a['i1']}&keys=]")
    import html

    assert html.unescape(_field(dom, r'<code id="action-text"[^>]*>(.*?)</code>')) == d["actions"][4]["action"]
