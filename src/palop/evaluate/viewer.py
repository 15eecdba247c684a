"""The run viewer: one self-contained HTML file that replays a run step by step (``palop view RUN``).

It reads what a run left (``trace.jsonl``, ``frames.sqlite``, ``dataset.sqlite`` and the crops,
``map-K.npz``, ``summary.json``, ``evaluation.json`` and its ground-truth set) and writes a page with
no server and no network: a timeline of the high-level actions, the agent's frame with its detections
and anchors, the action, its outcome, the plan and the state change, the occupancy map with the path
so far, the samples of each pair over time with the crops taken at that step, and each classifier's
predictions on G, the wrong ones first. Runs recorded without frames open too; the page shows what
exists. Every text from the run reaches the page as data and is set with ``textContent``.
"""

from __future__ import annotations

import base64
import io
import json
import sqlite3
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..rundir import RunDir, to_int

__all__ = ["write_view", "view_data"]

LEARNING_ACTIONS = ("observe", "explore_for", "train")


def _b64(data: bytes, mime: str) -> str:
    return f"data:{mime};base64," + base64.b64encode(data).decode()


def _thumb(path: Path, size: int) -> str | None:
    from PIL import Image

    try:
        im = Image.open(path).convert("RGB")
    except (OSError, ValueError):
        return None  # a crop that is gone or unreadable: the sample is counted, not shown
    im.thumbnail((size, size))
    buf = io.BytesIO()
    im.save(buf, "JPEG", quality=75)
    return _b64(buf.getvalue(), "image/jpeg")


def _inside(root: Path, rel: str) -> Path | None:
    p = (root / rel).resolve()
    return p if p.is_relative_to((root / "images").resolve()) else None


def _list(v) -> list:
    return v if isinstance(v, list) else []


def _actions(rd: RunDir) -> tuple[list[dict], list[dict]]:
    acts: list[dict] = []
    events: list[dict] = []
    for r in rd.records():
        ev = r.get("event")
        if ev == "action":
            name = str(r.get("action", "")).strip("()").split(" ")[0]
            it = to_int(r.get("iteration"))
            acts.append(
                {
                    "i0": it - to_int(r.get("ops")),
                    "i1": it,
                    "name": name,
                    "kind": name if name in LEARNING_ACTIONS else "base",
                    "action": str(r.get("action", "")),
                    "outcome": str(r.get("outcome", "")),
                    "plan": [str(x) for x in _list(r.get("plan"))][:8],
                    "plan_length": r.get("plan_length"),
                    "added": [str(x) for x in _list(r.get("added"))],
                    "removed": [str(x) for x in _list(r.get("removed"))],
                    "samples_added": to_int(r.get("samples_added")),
                    "pose": r.get("pose"),
                }
            )
        elif ev in ("refine", "after_train"):  # a refine visit after the goal, or after a Train action
            it = to_int(r.get("iteration"))
            loss = r.get("held_out_loss")
            acts.append(
                {
                    "i0": it - to_int(r.get("ops")),
                    "i1": it,
                    "name": ev,
                    "kind": ev,
                    "action": f"{ev}({r.get('pair', '')}, {r.get('object', '')})",
                    "outcome": str(r.get("outcome", ""))
                    + ("" if loss is None else f"; held-out loss before: {float(loss):.3f}"),
                    "plan": [],
                    "plan_length": None,
                    "added": [],
                    "removed": [],
                    "samples_added": to_int(r.get("samples_added")),
                    "pose": None,
                }
            )
        elif ev in ("start", "resumed", "no_plan", "end", "refine_end"):
            events.append(
                {
                    "event": ev,
                    "iteration": r.get("iteration"),
                    "text": str(r.get("result", r.get("stop", r.get("why", "")))),
                }
            )
    return acts, events


def _map(rd: RunDir) -> dict | None:
    from PIL import Image

    maps = rd.maps()
    if not maps:
        return None
    m = rd.load_map(maps[-1])
    grid = m["grid"]
    rgb = np.full(grid.shape + (3,), 235, np.uint8)  # unknown
    rgb[grid == 1] = (255, 255, 255)  # free
    rgb[grid == 2] = (60, 60, 70)  # occupied
    ii, jj = np.nonzero(grid)
    if len(ii) == 0:
        return None
    i0, i1, j0, j1 = (
        max(ii.min() - 4, 0),
        min(ii.max() + 5, grid.shape[0]),
        max(jj.min() - 4, 0),
        min(jj.max() + 5, grid.shape[1]),
    )
    crop = rgb[i0:i1, j0:j1]  # rows i: x, columns j: y
    img = np.flipud(np.transpose(crop, (1, 0, 2)))  # x to the right, y up
    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(img)).save(buf, "PNG", optimize=True)
    res, x0, y0 = float(m["res"]), float(m["x0"]), float(m["y0"])
    names = [str(n) for n in m["anchor_names"]] if "anchor_names" in m else []
    pos = m["anchor_pos"] if "anchor_pos" in m else np.zeros((0, 3))
    return {
        "src": _b64(buf.getvalue(), "image/png"),
        "x0": x0 + i0 * res,
        "y0": y0 + j0 * res,
        "w": int(i1 - i0),
        "h": int(j1 - j0),
        "res": res,
        "path": [[round(float(a), 3), round(float(b), 3)] for a, b in np.asarray(m["path"]).reshape(-1, 2)[::2]],
        "anchors": [{"name": n, "x": float(p[0]), "y": float(p[1])} for n, p in zip(names, pos)],
    }


def _samples(rd: RunDir, max_thumbs: int, size: int) -> list[dict]:
    if not rd.dataset.exists():
        return []
    db = sqlite3.connect(f"file:{rd.dataset}?mode=ro", uri=True)
    try:
        rows = db.execute(
            "SELECT step, type, prop, positive, source, file, const FROM samples ORDER BY step, id"
        ).fetchall()
    except sqlite3.Error as e:
        raise ConfigError(f"cannot read {rd.dataset}: {e}") from e
    finally:
        db.close()
    keep = set(range(len(rows)))
    if len(rows) > max_thumbs:
        keep = {int(i * (len(rows) - 1) / max(max_thumbs - 1, 1)) for i in range(max_thumbs)}
    out = []
    for k, (step, t, p, pos, source, file, const) in enumerate(rows):
        path = _inside(rd.root, file) if k in keep else None
        out.append(
            {
                "it": int(step),
                "pair": f"{t}:{p}",
                "pos": bool(pos),
                "source": source,
                "const": const,
                "src": _thumb(path, size) if path is not None else None,
            }
        )
    return out


def _predictions(rd: RunDir, size: int, per_pair: int) -> dict | None:
    if not rd.evaluation.exists():
        return None
    ev = json.loads(rd.evaluation.read_text())
    gt = Path(ev.get("gt", ""))
    out = {"variant": ev.get("variant"), "gt": str(gt), "pairs": {}}
    for key, row in sorted(ev.get("pairs", {}).items()):
        if row.get("precision") is None and not row.get("wrong"):
            continue
        shown = {}
        for which in ("wrong", "right"):
            srcs = []
            for rel in row.get(which, [])[:per_pair]:
                p = _inside(gt, rel) if gt.exists() else None
                src = _thumb(p, size) if p is not None else None
                if src:
                    srcs.append(src)
            shown[which] = srcs
        out["pairs"][key] = {
            "precision": row.get("precision"),
            "recall": row.get("recall"),
            "f1": row.get("f1"),
            "G": row.get("G"),
            "G_pos": row.get("G_pos"),
            "T": row.get("T"),
            **shown,
        }
    return out


def view_data(run_dir: Path, max_frames: int = 4000, max_thumbs: int = 3000, thumb: int = 56) -> dict[str, Any]:
    """Everything the viewer shows, as plain data (JSON-ready)."""
    from ..agent.frames import read_frames

    rd = RunDir(run_dir)
    if not rd.is_run() and not rd.trace.exists():
        inner = [p for p in (Path(run_dir) / "run", Path(run_dir) / "cell") if RunDir(p).is_run()]
        hint = f"; the run is in {inner[0]}" if inner else ""
        raise ConfigError(f"{run_dir} is not a run directory (no {RunDir.CONFIG} and no {RunDir.TRACE}){hint}")
    summary = rd.read_json(rd.summary) if rd.summary.exists() else {}
    config = rd.read_json(rd.config) if rd.config.exists() else {}
    acts, events = _actions(rd)
    frames = []
    for f in read_frames(rd.frames, limit=max_frames):
        m = f["meta"]
        frames.append(
            {
                "it": f["iteration"],
                "w": f["width"],
                "h": f["height"],
                "src": _b64(f["jpeg"], "image/jpeg"),
                "pose": m.get("pose"),
                "action": m.get("action", ""),
                "ok": m.get("ok", True),
                "error": m.get("error", ""),
                "dets": m.get("dets", []),
            }
        )
    samples = _samples(rd, max_thumbs, thumb)
    run_cfg = rd.run_config()
    iterations = max([int(summary.get("iterations", 0))] + [a["i1"] for a in acts] + [f["it"] for f in frames] + [0])
    return {
        "run": {
            "name": "/".join(rd.root.resolve().parts[-2:]),
            "scene": run_cfg.env.scene if run_cfg else None,
            "env": run_cfg.env.name if run_cfg else None,
            "detector": run_cfg.detector.spec if run_cfg else None,
            "iterations": iterations,
            "budget": run_cfg.agent.budget.iterations if run_cfg else None,
            "stop": summary.get("stop"),
            "learned": summary.get("learned", []),
            "samples": summary.get("samples", len(samples)),
            "label_accuracy": summary.get("label_accuracy"),
            "objects": summary.get("objects", {}),
        },
        "pairs": sorted({s["pair"] for s in samples} | set(config.get("pairs", []))),
        "actions": acts,
        "events": events,
        "frames": frames,
        "map": _map(rd),
        "samples": samples,
        "predictions": _predictions(rd, thumb, 12),
    }


def write_view(
    run_dir: Path, out: Path | None = None, max_frames: int = 4000, max_thumbs: int = 3000, thumb: int = 56
) -> Path:
    """Write the viewer of ``run_dir`` (default ``RUN/view.html``); returns its path."""
    data = view_data(run_dir, max_frames, max_thumbs, thumb)
    out = Path(out) if out else RunDir(run_dir).view
    # every "<" as its JSON escape: no run name or trace text can close the script ("</script>") or
    # open an HTML comment ("<!--") that hides the rest of the page from the parser
    blob = json.dumps(data, separators=(",", ":")).replace("<", "\\u003c")
    page = _PAGE.replace("/*DATA*/", blob)
    from ..safeio import atomic_write

    return atomic_write(out, page)


_PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="default-src 'none'; img-src data:; style-src 'unsafe-inline'; script-src 'unsafe-inline'">
<title>palop run viewer</title>
<style>
body{font:13px/1.35 system-ui,sans-serif;margin:0;color:#222;background:#fafafa}
header{padding:8px 14px;background:#263238;color:#eceff1}
header h1{font-size:16px;margin:0 0 2px}
#tl-wrap{padding:6px 14px;background:#fff;border-bottom:1px solid #ddd;position:sticky;top:0;z-index:2}
#timeline{width:100%;height:42px;display:block;cursor:pointer}
#slider{width:100%}
.legend span{display:inline-block;margin-right:12px}.legend i{display:inline-block;width:12px;height:10px;margin-right:4px;vertical-align:middle}
main{display:grid;grid-template-columns:minmax(380px,1.2fr) minmax(320px,1fr) minmax(300px,1fr);gap:10px;padding:10px 14px}
section{background:#fff;border:1px solid #ddd;border-radius:4px;padding:8px 10px;min-width:0}
h2{font-size:13px;margin:0 0 6px;color:#37474f;text-transform:uppercase;letter-spacing:.04em}
#frame{width:100%;image-rendering:pixelated;background:#111}
.muted{color:#777}.bad{color:#b71c1c}.good{color:#1b5e20}
ol,ul{margin:2px 0 6px 18px;padding:0}
code{font-size:12px}
.crops img{width:56px;height:56px;object-fit:contain;margin:1px;border:2px solid #ccc;background:#eee}
.crops img.pos{border-color:#43a047}.crops img.neg{border-color:#e53935}
.pair{margin-bottom:6px}
canvas.chart{width:100%;height:46px;display:block}
table{border-collapse:collapse}td,th{padding:1px 6px;text-align:right}th:first-child,td:first-child{text-align:left}
#help{font-size:12px}
</style></head><body>
<header><h1 id="title">palop run</h1><div id="subtitle" class="muted"></div></header>
<div id="tl-wrap">
<canvas id="timeline" height="42"></canvas>
<input id="slider" type="range" min="0" max="0" value="0" aria-label="iteration">
<div><b>iteration <span id="it">0</span></b> <span id="help" class="muted">left/right: frame, shift: 10 frames,
[ ]: action, home/end; click or drag the timeline</span>
<span class="legend" id="legend"></span></div>
</div>
<main>
<section><h2>What the agent saw</h2>
<canvas id="frame" width="10" height="10" data-iteration=""></canvas>
<div id="frame-info" class="muted"></div>
<div id="dets"></div>
</section>
<section><h2>The action</h2>
<div><code id="action-text"></code></div>
<div id="action-outcome"></div>
<div id="action-span" class="muted"></div>
<h2 style="margin-top:8px">The plan as it stood</h2><ol id="plan"></ol>
<h2>What changed</h2><ul id="changes"></ul>
</section>
<section><h2>The map</h2><canvas id="map" width="10" height="10" style="width:100%"></canvas>
<div id="map-info" class="muted"></div></section>
<section style="grid-column:1 / span 2"><h2>Samples per pair</h2><div id="pairs"></div></section>
<section><h2>Crops taken in this action</h2><div id="crops" class="crops"></div>
<h2 style="margin-top:8px">The run</h2><div id="run-info"></div></section>
<section style="grid-column:1 / span 3"><h2>Predictions on G (wrong first)</h2><div id="preds"></div></section>
</main>
<pre id="js-errors" class="bad"></pre>
<script id="data" type="application/json">/*DATA*/</script>
<script>
"use strict";
const errs=[];
function noteError(m){errs.push(String(m));document.getElementById("js-errors").textContent=errs.join("\\n");}
window.addEventListener("error",e=>noteError("error: "+e.message));
const origError=console.error;console.error=function(){noteError("console: "+Array.from(arguments).join(" "));origError.apply(console,arguments);};
const D=JSON.parse(document.getElementById("data").textContent);
const COLORS={base:"#1e88e5",observe:"#43a047",explore_for:"#fb8c00",train:"#8e24aa",refine:"#00897b"};
const $=id=>document.getElementById(id);
function el(tag,text,cls){const e=document.createElement(tag);if(text!==undefined&&text!==null)e.textContent=String(text);if(cls)e.className=cls;return e;}
const N=Math.max(D.run.iterations,1);
const frameIts=D.frames.map(f=>f.it);
const imgCache=new Map();
let cur=0;
function bsearch(arr,x){let lo=0,hi=arr.length-1,ans=-1;while(lo<=hi){const m=(lo+hi)>>1;if(arr[m]<=x){ans=m;lo=m+1;}else hi=m-1;}return ans;}
function actionAt(it){for(let k=0;k<D.actions.length;k++){const a=D.actions[k];if(it<=a.i1&&(it>a.i0||(a.i0===a.i1&&it===a.i1)))return k;}
  let best=-1;for(let k=0;k<D.actions.length;k++){if(D.actions[k].i1<=it)best=k;}return best;}
function setHead(){
  const r=D.run;$("title").textContent="palop run "+r.name;
  $("subtitle").textContent=[r.scene&&("scene "+r.scene),r.env&&("env "+r.env),r.detector&&("detector "+r.detector),
    r.iterations+" iterations"+(r.budget?(" of "+r.budget):""),r.stop&&("stopped on "+r.stop)].filter(Boolean).join(" \\u00b7 ");
  const lg=$("legend");for(const k of Object.keys(COLORS)){const s=el("span");const i=el("i");i.style.background=COLORS[k];s.appendChild(i);s.appendChild(document.createTextNode(k==="base"?"base action":k));lg.appendChild(s);}
  const ri=$("run-info");
  ri.appendChild(el("div","samples "+r.samples+(r.label_accuracy!=null?(", labels right "+(100*r.label_accuracy).toFixed(1)+"%"):"")));
  ri.appendChild(el("div","learned: "+((r.learned||[]).join(", ")||"none")));
  ri.appendChild(el("div","objects: "+Object.keys(r.objects||{}).join(", ")));
  if(!D.frames.length)$("frame-info").textContent="no frames recorded in this run (runs record them with [run.agent] record_frames; older runs have none)";
}
function drawTimeline(){
  const c=$("timeline"),w=c.clientWidth||800;c.width=w;const g=c.getContext("2d");g.clearRect(0,0,w,42);
  g.fillStyle="#eceff1";g.fillRect(0,8,w,24);
  for(const a of D.actions){const x0=a.i0/N*w,x1=Math.max(a.i1/N*w,x0+1);g.fillStyle=COLORS[a.kind]||"#999";g.fillRect(x0,8,x1-x0,24);}
  for(const a of D.actions){if(a.i1-a.i0<N/w*2){g.fillStyle=COLORS[a.kind]||"#999";g.fillRect(a.i1/N*w-1,4,3,32);}}  // short ones (train: no operations) as ticks
  g.fillStyle="#263238";for(const e of D.events){if(e.event==="resumed"||e.event==="no_plan"){g.fillRect(e.iteration/N*w-1,2,2,36);}}
  const x=cur/N*w;g.fillStyle="#d50000";g.fillRect(x-1,0,3,42);
}
function drawFrame(){
  const c=$("frame"),k=bsearch(frameIts,cur);const info=$("frame-info"),dets=$("dets");dets.textContent="";
  if(k<0){c.dataset.iteration="";if(D.frames.length)info.textContent="no frame yet";return;}
  const f=D.frames[k];c.dataset.iteration=String(f.it);
  const S=3;c.width=f.w*S;c.height=f.h*S;const g=c.getContext("2d");
  let im=imgCache.get(f.it);
  const paint=()=>{g.imageSmoothingEnabled=false;g.drawImage(im,0,0,f.w*S,f.h*S);g.lineWidth=2;g.font="bold 12px system-ui";
    for(const d of f.dets){const [x0,y0,x1,y1]=d.box;g.strokeStyle=d.const?"#ffeb3b":"#90caf9";g.strokeRect(x0*S,y0*S,(x1-x0)*S,(y1-y0)*S);
      const lab=d.type+(d.const?(" "+d.const):"")+" "+d.score.toFixed(2);g.fillStyle="rgba(0,0,0,.6)";g.fillRect(x0*S,Math.max(y0*S-15,0),g.measureText(lab).width+6,15);
      g.fillStyle="#fff";g.fillText(lab,x0*S+3,Math.max(y0*S-3,12));}};
  if(!im){im=new Image();im.onload=()=>{if(c.dataset.iteration===String(f.it))paint();};im.src=f.src;imgCache.set(f.it,im);if(imgCache.size>200)imgCache.delete(imgCache.keys().next().value);}
  if(im.complete&&im.naturalWidth)paint();
  info.textContent="frame of iteration "+f.it+": "+f.action+(f.ok?" (ok)":" (failed: "+f.error+")")+(f.pose?("; pose x "+f.pose[0].toFixed(2)+" y "+f.pose[1].toFixed(2)+" yaw "+Math.round(f.pose[2])+"\\u00b0 horizon "+Math.round(f.pose[3])+"\\u00b0"):"");
  for(const d of f.dets){dets.appendChild(el("div",d.type+" "+(d.const?("\\u2192 "+d.const+(d.at?(" at ("+d.at[0]+", "+d.at[1]+")"):"")):"(not anchored)")+" score "+d.score,d.const?"":"muted"));}
}
function drawAction(){
  const k=actionAt(cur);const t=$("action-text"),o=$("action-outcome"),sp=$("action-span"),pl=$("plan"),ch=$("changes");
  pl.textContent="";ch.textContent="";
  if(k<0){t.textContent="(before the first action: the agent looks around)";o.textContent="";sp.textContent="";return;}
  const a=D.actions[k];t.textContent=a.action;t.style.color=COLORS[a.kind]||"#222";
  o.textContent="outcome: "+a.outcome+(a.samples_added?("; +"+a.samples_added+" samples"):"");o.className=/fail|unreach|not visible|gave up/.test(a.outcome)?"bad":"";
  sp.textContent="iterations "+a.i0+"\\u2013"+a.i1+" (action "+(k+1)+" of "+D.actions.length+")";
  a.plan.forEach((p,i)=>pl.appendChild(el("li",p,i===0?"":"muted")));if(a.plan_length>a.plan.length)pl.appendChild(el("li","\\u2026 "+(a.plan_length-a.plan.length)+" more","muted"));
  for(const x of a.added)ch.appendChild(el("li","+ "+x,"good"));for(const x of a.removed)ch.appendChild(el("li","\\u2212 "+x,"bad"));
  if(!a.added.length&&!a.removed.length)ch.appendChild(el("li","nothing","muted"));
}
let mapImg=null;
function drawMap(){
  const c=$("map"),M=D.map;if(!M){$("map-info").textContent="no map saved in this run";return;}
  const S=Math.max(1,Math.floor(420/Math.max(M.w,M.h)));c.width=M.w*S;c.height=M.h*S;const g=c.getContext("2d");
  const X=x=>(x-M.x0)/M.res*S,Y=y=>(M.h-(y-M.y0)/M.res)*S;
  const paint=()=>{g.imageSmoothingEnabled=false;g.drawImage(mapImg,0,0,M.w*S,M.h*S);
    const pts=D.frames.length?D.frames.filter(f=>f.it<=cur&&f.pose).map(f=>f.pose):D.actions.filter(a=>a.i1<=cur&&a.pose).map(a=>a.pose);
    g.strokeStyle="#1e88e5";g.lineWidth=2;g.beginPath();pts.forEach((p,i)=>{i?g.lineTo(X(p[0]),Y(p[1])):g.moveTo(X(p[0]),Y(p[1]));});g.stroke();
    const seen=new Map();for(const f of D.frames){if(f.it>cur)break;for(const d of f.dets)if(d.const&&d.at)seen.set(d.const,d.at);}
    const anchors=D.frames.length?Array.from(seen,([n,a])=>({name:n,x:a[0],y:a[1]})):M.anchors;
    g.font="11px system-ui";for(const a of anchors){g.fillStyle="#e53935";g.beginPath();g.arc(X(a.x),Y(a.y),4,0,7);g.fill();g.fillStyle="#000";g.fillText(a.name,X(a.x)+5,Y(a.y)-4);}
    if(pts.length){const p=pts[pts.length-1],r=(p[2]||0)*Math.PI/180;g.fillStyle="#d50000";g.beginPath();g.arc(X(p[0]),Y(p[1]),5,0,7);g.fill();
      g.strokeStyle="#d50000";g.beginPath();g.moveTo(X(p[0]),Y(p[1]));g.lineTo(X(p[0])+14*Math.cos(r),Y(p[1])-14*Math.sin(r));g.stroke();}
    $("map-info").textContent=anchors.length+" anchors so far; the map as the run ended";};
  if(!mapImg){mapImg=new Image();mapImg.onload=paint;mapImg.src=M.src;}else if(mapImg.complete)paint();
}
const pairSeries={};
function buildPairs(){
  const box=$("pairs");
  for(const p of D.pairs){pairSeries[p]={its:[],pos:[],neg:[]};}
  let counts={};for(const s of D.samples){const q=pairSeries[s.pair]||(pairSeries[s.pair]={its:[],pos:[],neg:[]});const c=counts[s.pair]||(counts[s.pair]=[0,0]);c[s.pos?0:1]++;q.its.push(s.it);q.pos.push(c[0]);q.neg.push(c[1]);}
  for(const p of Object.keys(pairSeries).sort()){if(!pairSeries[p].its.length)continue;const d=el("div",null,"pair");const lab=el("div");lab.dataset.pair=p;d.appendChild(lab);const cv=el("canvas",null,"chart");cv.height=46;cv.dataset.pair=p;d.appendChild(cv);box.appendChild(d);}
  if(!box.children.length)box.appendChild(el("div","no samples in this run","muted"));
}
function drawPairs(){
  for(const cv of document.querySelectorAll("canvas.chart")){const p=cv.dataset.pair,q=pairSeries[p];const w=cv.clientWidth||400;cv.width=w;const g=cv.getContext("2d");
    const mx=Math.max(1,q.pos[q.pos.length-1],q.neg[q.neg.length-1]);const k=bsearch(q.its,cur);
    for(const [arr,col] of [[q.pos,"#43a047"],[q.neg,"#e53935"]]){g.strokeStyle=col;g.lineWidth=1.5;g.beginPath();g.moveTo(0,44);
      q.its.forEach((it,i)=>{g.lineTo(it/N*w,44-arr[i]/mx*40);});g.lineTo(w,44-arr[arr.length-1]/mx*40);g.stroke();}
    g.fillStyle="#d50000";g.fillRect(cur/N*w-1,0,2,46);
    const lab=cv.previousSibling;lab.textContent=p+": +"+(k>=0?q.pos[k]:0)+" \\u2212"+(k>=0?q.neg[k]:0)+" by iteration "+cur+" (final +"+q.pos[q.pos.length-1]+" \\u2212"+q.neg[q.neg.length-1]+")";}
}
function drawCrops(){
  const box=$("crops");box.textContent="";const k=actionAt(cur);if(k<0)return;const a=D.actions[k];
  const got=D.samples.filter(s=>s.it>a.i0&&s.it<=a.i1);
  if(!got.length){box.appendChild(el("div","none","muted"));return;}
  for(const s of got.slice(0,60)){if(!s.src)continue;const im=el("img",null,s.pos?"pos":"neg");im.src=s.src;im.title=s.pair+" "+(s.pos?"positive":"negative")+" ("+s.source+", "+s.const+", iteration "+s.it+")";box.appendChild(im);}
  if(got.length>60)box.appendChild(el("div","\\u2026 "+(got.length-60)+" more","muted"));
}
function buildPreds(){
  const box=$("preds"),P=D.predictions;
  if(!P){box.appendChild(el("div","not evaluated yet (palop evaluate RUN --gt G, then palop view again)","muted"));return;}
  box.appendChild(el("div","variant "+P.variant+", ground-truth set "+P.gt,"muted"));
  for(const [k,r] of Object.entries(P.pairs)){const d=el("div",null,"pair");
    const f=v=>v==null?"-":Number(v).toFixed(2);
    d.appendChild(el("div",k+": precision "+f(r.precision)+", recall "+f(r.recall)+", F1 "+f(r.f1)+" on |G| "+r.G+" ("+r.G_pos+" positive), |T| "+r.T));
    const c=el("div",null,"crops");for(const s of r.wrong){const im=el("img",null,"neg");im.src=s;im.title="wrong";c.appendChild(im);}
    for(const s of r.right){const im=el("img",null,"pos");im.src=s;im.title="right";c.appendChild(im);}d.appendChild(c);box.appendChild(d);}
}
function render(){$("it").textContent=String(cur);$("slider").value=String(cur);drawTimeline();drawFrame();drawAction();drawMap();drawPairs();drawCrops();}
function go(it){cur=Math.max(0,Math.min(N,Math.round(it)));render();}
function stepFrames(n){if(!frameIts.length){go(cur+n);return;}let k=bsearch(frameIts,cur);k=Math.max(0,Math.min(frameIts.length-1,k+n));go(frameIts[k]);}
function stepActions(n){const k=actionAt(cur);const j=Math.max(0,Math.min(D.actions.length-1,(k<0?-1:k)+n));if(D.actions.length)go(D.actions[j].i1);}
function fromHash(){const m=/it=(\\d+)/.exec(location.hash);if(m)go(parseInt(m[1],10));
  const k=/keys=([^&]+)/.exec(location.hash);  // keys pressed after loading (a link to a step, and the tests)
  if(k)for(const key of decodeURIComponent(k[1]).split(","))window.dispatchEvent(new KeyboardEvent("keydown",{key:key.replace(/^S-/,""),shiftKey:key.startsWith("S-")}));}
setHead();buildPairs();buildPreds();
const sl=$("slider");sl.max=String(N);sl.addEventListener("input",()=>go(parseInt(sl.value,10)));
const tl=$("timeline");let drag=false;
const at=e=>{const r=tl.getBoundingClientRect();go((e.clientX-r.left)/r.width*N);};
tl.addEventListener("mousedown",e=>{drag=true;at(e);});window.addEventListener("mousemove",e=>{if(drag)at(e);});window.addEventListener("mouseup",()=>{drag=false;});
window.addEventListener("keydown",e=>{if(e.key==="ArrowRight"){stepFrames(e.shiftKey?10:1);e.preventDefault();}else if(e.key==="ArrowLeft"){stepFrames(e.shiftKey?-10:-1);e.preventDefault();}
  else if(e.key==="]"||e.key==="PageDown"){stepActions(1);e.preventDefault();}else if(e.key==="["||e.key==="PageUp"){stepActions(-1);e.preventDefault();}
  else if(e.key==="Home"){go(0);}else if(e.key==="End"){go(N);}});
window.addEventListener("resize",render);window.addEventListener("hashchange",fromHash);
go(0);fromHash();
document.body.dataset.readyMs=performance.now().toFixed(1);
</script></body></html>
"""
