"""Experiments from a config file: scenes x methods x detectors x seeds (and the offline baseline), on
any registered environment; per cell collect G, run the agent, train, evaluate; then the table across
scenes with its spread.

```toml
[experiment]
name = "grid-methods"
scenes = ["grid_1", "grid_2"]          # scene names, or the environment's splits (train, val, test, development, heldout)
methods = ["paper", "palop"]           # shipped methods or method files (default: palop)
detectors = ["gt"]                     # detector specs (gt -> variant gtd, learned -> nd), or {label = "spec"}
seeds = [0]
baseline = false                       # the offline baseline of each scene (trained on G-train)
baseline_seeds = [0]                   # G-train draws of the baseline (its own spread; 0 is G's seed + 1000)
[ablations]
palop = "leave-one-out"                # palop minus each of its changes against paper; "add-one": paper plus each;
                                       # ["leave-one-out", "add-one"]: both
[run.env]                              # tables of the config tree, over every method
name = "grid"
```

A variant is METHOD-DETECTOR (``palop-gtd``); a cell ``SCENE/VARIANT-SEED``. Each cell records the hash
of its resolved config in ``cell.json``: a rerun whose cell config differs from the one on disk is
refused with both hashes and the keys that changed (``rerun_changed`` reruns those cells instead),
never reused silently. A finished cell holds ``done.json`` (a rerun skips it), a failed one
``failed.json`` with the error (the other cells go on). Cells run on a local process pool or on Ray.
"""

from __future__ import annotations

import json
import os
import shutil
import time
import traceback
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from ..config import (
    ConfigKeyError,
    DetectorConfig,
    Layers,
    RunConfig,
    ablations,
    build,
    config_hash,
    flatten,
    load_method,
    nest,
    parse_set,
    read_toml,
)
from ..config.tree import validate_tree
from ..errors import ConfigError, MissingDependencyError
from ..rundir import RunDir, code_version, die_with_parent, write_json

__all__ = [
    "Cell",
    "ChangedCellsError",
    "ExperimentConfig",
    "aggregate",
    "cell_config",
    "expand_scenes",
    "load_config",
    "plan_cells",
    "run_cell",
    "run_experiment",
]

CELL_RECORD = "cell.json"  # a cell's resolved config and its hash, written before the cell runs
MOVED = {
    "variants": "give [experiment] detectors (a variant is METHOD-DETECTOR) and methods",
    "gt_poses": "give [run.groundtruth] poses",
    "gt_seed": "give [run.groundtruth] seed",
    "retrain_final": "give [run.train] retrain_final, or a method that sets it (palop does)",
    "iterations": "give [run.agent.budget] iterations",
    "sufficient": "give [run.agent.observe] sufficient",
    "pairs": "give [run.domain] pairs",
    "classifier": "give [run.classifier] (a table, or its spec string)",
}
KEYS = ("name", "scenes", "methods", "detectors", "seeds", "baseline", "baseline_method", "baseline_seeds", "out")


@dataclass
class ExperimentConfig:
    """An experiment: which cells, and each variant's resolved run config (before a cell's scene,
    seed and detector are set on it)."""

    name: str = "experiment"
    scenes: list[str] = field(default_factory=list)
    methods: list[str] = field(default_factory=lambda: ["palop"])
    detectors: dict[str, DetectorConfig] = field(default_factory=lambda: {"gtd": DetectorConfig("gt")})
    seeds: list[int] = field(default_factory=lambda: [0])
    baseline: bool = True
    baseline_method: str = ""  # whose classifier the offline baseline trains (default: the first method)
    # the baseline's G-train draws: seed k trains on G-train drawn with G's seed + G_TRAIN_OFFSET + k
    baseline_seeds: list[int] = field(default_factory=lambda: [0])
    out: str = "runs/experiments/experiment"
    ablations: dict[str, str] = field(default_factory=dict)  # method -> leave-one-out | add-one
    # method (or ablation variant) name -> its resolved run config
    method_configs: dict[str, RunConfig] = field(default_factory=dict)
    source: str = ""

    @property
    def variants(self) -> list[str]:
        """METHOD-DETECTOR for every method (ablation variants included) and detector."""
        return [f"{m}-{d}" for m in self.method_configs for d in self.detectors]

    def variant(self, name: str) -> tuple[str, str]:
        """(method, detector label) of a variant name."""
        for m in self.method_configs:
            for d in self.detectors:
                if name == f"{m}-{d}":
                    return m, d
        raise ConfigError(f"variant {name!r} is not one of this experiment's: {', '.join(self.variants)}")

    @property
    def env(self) -> str:
        """The environment every method runs on (the first method's; all must agree)."""
        return next(iter(self.method_configs.values())).env.name

    def to_dict(self) -> dict:
        """What the experiment's config.json holds: its keys and every variant's resolved tree."""
        return {
            **{k: getattr(self, k) for k in ("name", "scenes", "methods", "seeds", "baseline", "out", "ablations")},
            **({"baseline_seeds": self.baseline_seeds} if self.baseline_seeds != [0] else {}),
            "baseline_method": self.baseline_method or self.methods[0],
            "detectors": {k: asdict(v) for k, v in self.detectors.items()},
            "variants": self.variants,
            "methods_resolved": {k: v.to_dict() for k, v in self.method_configs.items()},
            "source": self.source,
        }


def load_config(
    path: Path, sets: list[str] | tuple[str, ...] = (), methods: list[str] | None = None
) -> ExperimentConfig:
    """Read and check an experiment TOML before anything runs: keys, value types, scenes, methods;
    ``sets`` (``KEY=VALUE`` of the config tree) go over its ``[run]`` tables, for every method;
    ``methods`` replaces ``[experiment] methods``.

    Raises:
        ConfigError: naming the file, the line, the key and what is allowed.
    """
    path = Path(path)
    raw, where = read_toml(path)
    at = lambda key: where.get(key, str(path))  # noqa: E731
    unknown = sorted(set(raw) - {"experiment", "run", "ablations"})
    if unknown:
        raise ConfigError(
            f"{at(unknown[0])}: unknown table [{unknown[0]}] (tables: [experiment], [ablations], [run.*])"
        )
    sec = raw.get("experiment")
    if not isinstance(sec, dict):
        raise ConfigError(f"{path}: needs an [experiment] table")
    for k in sec:
        if k in MOVED:
            raise ConfigError(f"{at('experiment.' + k)}: [experiment] {k} is no longer read: {MOVED[k]}")
        if k not in KEYS:
            raise ConfigError(f"{at('experiment.' + k)}: unknown key [experiment] {k} (keys: {', '.join(KEYS)})")
    cfg = ExperimentConfig(name=_typed(sec, "name", str, "experiment", at), source=str(path))
    cfg.out = _typed(sec, "out", str, f"runs/experiments/{cfg.name}", at)
    cfg.methods = list(methods) if methods else _typed(sec, "methods", list, ["palop"], at)
    cfg.seeds = _typed(sec, "seeds", list, [0], at)
    cfg.baseline = _typed(sec, "baseline", bool, True, at)
    cfg.baseline_method = _typed(sec, "baseline_method", str, "", at)
    cfg.baseline_seeds = _typed(sec, "baseline_seeds", list, [0], at)
    if (
        not cfg.baseline_seeds
        or len(set(cfg.baseline_seeds)) != len(cfg.baseline_seeds)
        or not all(isinstance(x, int) and not isinstance(x, bool) and 0 <= x < 1000 for x in cfg.baseline_seeds)
    ):
        raise ConfigError(
            f"{at('experiment.baseline_seeds')}: [experiment] baseline_seeds must be distinct integers in 0..999, "
            f"got {cfg.baseline_seeds}"
        )
    if not cfg.methods or not all(isinstance(m, str) for m in cfg.methods) or len(set(cfg.methods)) < len(cfg.methods):
        raise ConfigError(f"{at('experiment.methods')}: [experiment] methods must be distinct method names or files")
    if (
        not cfg.seeds
        or len(set(cfg.seeds)) != len(cfg.seeds)
        or not all(isinstance(x, int) and not isinstance(x, bool) and 0 <= x < 2**31 for x in cfg.seeds)
    ):
        raise ConfigError(
            f"{at('experiment.seeds')}: [experiment] seeds must be distinct integers in 0..2**31-1, got {cfg.seeds}"
        )
    cfg.detectors = _detectors(sec.get("detectors", ["gt"]), at("experiment.detectors"))
    run_table = raw.get("run", {})
    if not isinstance(run_table, dict):
        raise ConfigError(f"{at('run')}: [run] must be a table of the config tree")
    run_where = {k[len("run.") :]: v for k, v in where.items() if k.startswith("run.")}
    base_dir = path.parent

    def with_run(layers: Layers, label: str) -> RunConfig:
        layers.add(run_table, run_where)
        for item in sets:
            key, value = parse_set(item)
            layers.add(nest(key, value), f"--set {item}")
        try:
            return build(layers)
        except ConfigKeyError as e:
            raise ConfigKeyError(f"run.{e.path}", e.detail + f" (method {label})", e.where) from None

    loaded = {}
    for m in cfg.methods:
        ref = m if Path(m).suffix != ".toml" or Path(m).is_absolute() else str(base_dir / m)
        loaded[m] = load_method(ref if Path(ref).exists() else m)
        cfg.method_configs[_label(m)] = with_run(loaded[m].stack(), m)
    abl = raw.get("ablations", {})
    if not isinstance(abl, dict):
        raise ConfigError(f'{at("ablations")}: [ablations] must be a table: METHOD = "leave-one-out" or "add-one"')
    for m, spec in abl.items():
        if m not in loaded:
            raise ConfigError(f"{at('ablations.' + m)}: [ablations] {m}: not one of [experiment] methods")
        done = []
        # one kind, a table {kind, against}, or a list of kinds (both ablations of one method)
        for one in spec if isinstance(spec, list) else [spec]:
            kind, against = (one, "paper") if isinstance(one, str) else (one.get("kind"), one.get("against", "paper"))
            try:
                variants = ablations(loaded[m], load_method(against), kind)
            except (ConfigError, AttributeError) as e:
                raise ConfigError(f"{at('ablations.' + m)}: {e}") from None
            for label, rc in variants.items():
                lay = Layers()
                lay.add(rc.to_dict(), f"[ablations] {m}")
                cfg.method_configs[label] = with_run(lay, label)
            done.append(f"{kind} against {against}")
        cfg.ablations[m] = "; ".join(done)
    envs = {rc.env.name for rc in cfg.method_configs.values()}
    if len(envs) > 1:
        raise ConfigError(
            f"{path}: the methods run on different environments ({', '.join(sorted(envs))}); set [run.env]"
        )
    cfg.scenes = expand_scenes(
        _typed(sec, "scenes", list, [], at), cfg.env, f"{at('experiment.scenes')}: [experiment] scenes"
    )
    if cfg.baseline_method and _label(cfg.baseline_method) not in cfg.method_configs:
        raise ConfigError(f"{at('experiment.baseline_method')}: not one of [experiment] methods")
    return cfg


def _label(method: str) -> str:
    """A method's name in variant names: a shipped name as it is, a file by its stem."""
    return Path(method).stem if Path(method).suffix == ".toml" else method


def _typed(sec: dict, key: str, typ: type, default: Any, at: Callable[[str], str]) -> Any:
    if key not in sec:
        return default
    v = sec[key]
    if not isinstance(v, typ) or (typ is not bool and isinstance(v, bool)):
        want = {str: "a string", list: "a list", bool: "true or false"}[typ]
        raise ConfigError(f"{at('experiment.' + key)}: [experiment] {key} must be {want}, got {json.dumps(v)}")
    return v


def _detectors(spec: Any, where: str) -> dict[str, DetectorConfig]:
    """``["gt", "learned"]`` or ``{gtd = "gt", nd = "learned:W"}`` -> label -> DetectorConfig."""
    if isinstance(spec, str):
        spec = [spec]
    if isinstance(spec, list):
        pairs = []
        for s in spec:
            if not isinstance(s, str):
                raise ConfigError(f"{where}: [experiment] detectors holds specs (strings), got {s!r}")
            d = DetectorConfig.from_spec(s)
            pairs.append((d.label if d.label in ("gtd", "nd") and not d.options else s.replace(":", "_"), d))
    elif isinstance(spec, dict):
        pairs = []
        for k, v in spec.items():
            if isinstance(v, str):
                pairs.append((k, DetectorConfig.from_spec(v)))
            elif isinstance(v, dict) and set(v) <= {"kind", "options"} and isinstance(v.get("options", {}), dict):
                pairs.append((k, DetectorConfig(**v)))
            else:
                raise ConfigError(
                    f"{where}: [experiment] detectors {k}: a spec or a table {{ kind = ..., options = {{ ... }} }}, "
                    f"got {v!r}"
                )
    else:
        raise ConfigError(f"{where}: [experiment] detectors must be a list of specs or a table label = spec")
    out = dict(pairs)
    if len(out) < len(pairs) or not out:
        raise ConfigError(f"{where}: [experiment] detectors must name distinct detectors")
    for k, d in out.items():  # a bad option fails here, naming the file, not in each of its cells
        try:
            validate_tree(d, f"experiment.detectors.{k}")
        except ConfigKeyError as e:
            raise ConfigError(f"{where}: {e}") from None
    return out


def expand_scenes(items: list[str], env: str = "household", where: str = "scenes") -> list[str]:
    """Scene names and the environment's splits (``train``, ``val``, ``test``, ``development``: val and
    test, ``heldout``) as scene
    names, each once; each name checked by the environment when it can say."""
    from ..registry import ENVIRONMENTS

    cls = ENVIRONMENTS.entry(env).load()
    scenes: list[str] = []
    for sc in items:
        if not isinstance(sc, str):
            raise ConfigError(f"{where}: scene names are strings, got {sc!r}")
        if sc in ("train", "val", "test", "development", "heldout") and hasattr(cls, "scene_names"):
            scenes += cls.scene_names(sc)
        else:
            if hasattr(cls, "check_scene"):
                try:
                    cls.check_scene(sc)
                except ConfigError as e:
                    raise ConfigError(f"{where}: {e}") from None
            scenes.append(sc)
    if not scenes:
        raise ConfigError(f"{where} is empty")
    if len(set(scenes)) != len(scenes):
        dup = next(sc for sc in scenes if scenes.count(sc) > 1)
        raise ConfigError(f"{where} lists {dup!r} twice (a cell would run twice)")
    return scenes


@dataclass(frozen=True)
class Cell:
    """One unit of an experiment: an agent run (scene, variant, seed) or a scene's offline baseline."""

    kind: str  # "agent" or "baseline"
    scene: str
    variant: str
    seed: int

    @property
    def key(self) -> str:
        """The cell's directory under the experiment's out: SCENE/VARIANT-SEED, SCENE/offline (the
        baseline's first G-train draw) or SCENE/offline-K (draw K)."""
        if self.kind == "agent":
            return f"{self.scene}/{self.variant}-{self.seed}"
        return f"{self.scene}/offline" if self.seed == 0 else f"{self.scene}/offline-{self.seed}"

    @property
    def train_gt(self) -> str:
        """A baseline cell's G-train folder under the experiment's out (``SCENE/G-train``, ``-K``)."""
        return f"{self.scene}/G-train" if self.seed == 0 else f"{self.scene}/G-train-{self.seed}"


def plan_cells(cfg: ExperimentConfig) -> list[Cell]:
    """Every cell of the experiment, agent runs first, then the baselines."""
    cells = [Cell("agent", s, v, seed) for s in cfg.scenes for v in cfg.variants for seed in cfg.seeds]
    if cfg.baseline:
        cells += [Cell("baseline", s, "offline", k) for s in cfg.scenes for k in cfg.baseline_seeds]
    return cells


def cell_config(cfg: ExperimentConfig, cell: Cell) -> RunConfig:
    """A cell's run: its variant's tree with the cell's scene, seed and detector (a baseline cell: the
    baseline method's tree with the scene; its detector and seed do not matter)."""
    if cell.kind == "baseline":
        rc = cfg.method_configs[_label(cfg.baseline_method or cfg.methods[0])]
        return replace(rc, env=replace(rc.env, scene=cell.scene), agent=replace(rc.agent, seed=0))
    method, det = cfg.variant(cell.variant)
    rc = cfg.method_configs[method]
    return replace(
        rc, env=replace(rc.env, scene=cell.scene), agent=replace(rc.agent, seed=cell.seed), detector=cfg.detectors[det]
    )


def _record(cfg: RunConfig, cell: Cell) -> dict:
    """What a baseline cell depends on: the scene, G, its G-train draw and the classifier; an agent cell:
    all of its tree."""
    d = cfg.to_dict()
    if cell.kind == "baseline":
        d = {k: d[k] for k in ("env", "classifier", "groundtruth")}
        if cell.seed:
            d["baseline_seed"] = cell.seed
    return d


class ChangedCellsError(ConfigError):
    """Cells on disk were run under another config than the experiment's now."""


def check_cells(cfg: ExperimentConfig, rerun_changed: bool = False) -> list[Cell]:
    """The cells whose folder holds a run of another config: refused (ChangedCellsError listing each
    with both hashes and the changed keys) or, with ``rerun_changed``, their folders moved aside to
    ``KEY.replaced-HASH`` so that they run anew. Returns the cells to rerun.

    A key that the cell's record lacks (an option added to palop since the cell ran) and that the
    experiment leaves at its default is no change: the cell ran what that default does."""
    root = Path(cfg.out)
    changed: list[tuple[Cell, str, str, list[str]]] = []
    defaults = flatten(RunConfig().to_dict())
    for c in plan_cells(cfg):
        d = root / c.key
        if not d.exists() or not any(d.iterdir()):
            continue
        want = _record(cell_config(cfg, c), c)
        rec_path = d / CELL_RECORD
        try:
            rec = json.loads(rec_path.read_text())
            old, have = str(rec["hash"]), rec["config"]
        except (OSError, ValueError, KeyError, TypeError):
            changed.append((c, "none", config_hash(want), ["(no cell.json: run by an older palop)"]))
            continue
        if old != config_hash(want):
            a, b = flatten(have) if isinstance(have, dict) else {}, flatten(want)
            keys = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
            # a key the cell's palop did not have yet, at its default (what that palop did): the same run
            keys = [k for k in keys if not (k not in a and k in defaults and b[k] == defaults[k])]
            if keys:
                changed.append((c, old, config_hash(want), [f"{k}: {a.get(k)!r} -> {b.get(k)!r}" for k in keys]))
    if changed and not rerun_changed:
        lines = [f"  {c.key}: on disk {old}, now {new}; {'; '.join(keys[:6])}" for c, old, new, keys in changed[:20]]
        more = f"\n  ... and {len(changed) - 20} more" if len(changed) > 20 else ""
        raise ChangedCellsError(
            f"{len(changed)} cell(s) in {root} were run under another config than {cfg.source or 'the experiment'} "
            "gives now:\n" + "\n".join(lines) + more + "\nrerun them with --rerun-changed (their folders are kept "
            "as KEY.replaced-HASH), or give another --out"
        )
    for c, old, _, _ in changed:
        d = root / c.key
        os.replace(d, d.with_name(f"{d.name}.replaced-{old}-{time.strftime('%Y%m%d%H%M%S')}"))
    return [c for c, *_ in changed]


def run_cell(cfg: ExperimentConfig, cell: Cell, progress: Callable[[str, dict], None] | None = None) -> dict:
    """One cell, start to end (:func:`palop.pipeline.run_scene`); returns what it wrote to ``done.json``."""
    root = Path(cfg.out)
    cdir = RunDir(root / cell.key)
    if cdir.done.exists():
        return cdir.read_json(cdir.done)
    cdir.root.mkdir(parents=True, exist_ok=True)
    with cdir.lock():  # one writer a cell: a second run of the experiment stops here with the holder's pid
        return _run_cell(cfg, cell, cdir, root, progress)


def _run_cell(cfg: ExperimentConfig, cell: Cell, cdir: RunDir, root: Path, progress) -> dict:
    from ..evaluate.evaluation import offline_baseline
    from ..pipeline import ground_truth_set, run_scene

    if cdir.done.exists():  # finished by another process while this one waited
        return cdir.read_json(cdir.done)
    t0 = time.perf_counter()
    rc = cell_config(cfg, cell)
    rec = _record(rc, cell)
    write_json(cdir.root / CELL_RECORD, {"hash": config_hash(rec), "config": rec, "code": code_version()})
    if cell.kind == "baseline":
        times: dict[str, float] = {}
        gt = ground_truth_set(rc, root / cell.scene / "G")
        times["collect_gt"] = time.perf_counter() - t0
        t = time.perf_counter()
        train_gt = ground_truth_set(rc, root / cell.train_gt, seed=rc.groundtruth.train_seed + cell.seed)
        times["collect_train_gt"] = time.perf_counter() - t
        t = time.perf_counter()
        ev = offline_baseline(train_gt, gt, rc.classifier)
        times["train_and_evaluate"] = time.perf_counter() - t
        write_json(cdir.evaluation, ev)
        evaluation = cdir.evaluation
    else:
        r = run_scene(
            rc,
            cdir.root,
            gt=root / cell.scene / "G",
            variant=cell.variant,
            progress=(lambda st, p: progress(cell.key, p) if st == "agent" else None) if progress else None,
        )
        times, ev = r["seconds"], r["evaluation"]
        evaluation = RunDir(r["run"]).evaluation
    times["total"] = time.perf_counter() - t0
    done = {
        "cell": asdict(cell),
        "key": cell.key,
        "config_hash": config_hash(rec),
        "seconds": times,
        "evaluation": str(evaluation),
        "weighted": ev["weighted"],
    }
    write_json(cdir.done, done)
    (cdir.root / "failed.json").unlink(missing_ok=True)
    return done


def _cell_job(args) -> dict:
    cfg, cell = args
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # pragma: no cover
        pass
    try:
        return run_cell(cfg, cell)
    except Exception as e:  # noqa: BLE001 - a failed cell is recorded, the others go on
        cdir = Path(cfg.out) / cell.key
        cdir.mkdir(parents=True, exist_ok=True)
        rec = {
            "cell": asdict(cell),
            "key": cell.key,
            "error": f"{type(e).__name__}: {e}",
            "traceback": traceback.format_exc(),
        }
        write_json(cdir / "failed.json", rec)
        return rec


def run_experiment(
    cfg: ExperimentConfig,
    executor: str = "local",
    workers: int | None = None,
    address: str | None = None,
    progress: Callable[[dict], None] | None = None,
    rerun_changed: bool = False,
) -> dict:
    """Run every cell not yet done (after :func:`check_cells`), then aggregate. Returns the aggregate
    (also ``OUT/aggregate.json``)."""
    if executor not in ("local", "ray"):
        raise ConfigError(f"--executor must be local or ray, not {executor!r}")
    root = Path(cfg.out)
    root.mkdir(parents=True, exist_ok=True)
    check_cells(cfg, rerun_changed)
    write_json(RunDir(root).config, cfg.to_dict())
    todo = [c for c in plan_cells(cfg) if not RunDir(root / c.key).done.exists()]
    results: list[dict] = []

    def took(r: dict) -> None:
        results.append(r)
        if progress:
            progress(r)

    if executor == "local":
        workers = workers or max(1, min(os.cpu_count() or 1, len(todo)))
        if workers == 1 or len(todo) <= 1:
            for c in todo:
                took(_cell_job((cfg, c)))
        else:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor, as_completed

            with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"), initializer=die_with_parent) as ex:
                for f in as_completed([ex.submit(_cell_job, (cfg, c)) for c in todo]):
                    took(f.result())
    else:
        _run_on_ray(cfg, todo, workers, address, took)
    return aggregate(cfg)


def _run_on_ray(cfg: ExperimentConfig, todo: list[Cell], workers, address, took) -> None:
    # nothing of palop reaches the network: Ray's usage statistics off before Ray is imported
    os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
    try:
        import ray
    except ImportError as e:
        raise MissingDependencyError("the Ray executor needs Ray: pip install 'palop[ray]'") from e
    started = False
    if not ray.is_initialized():
        kw = {"address": address} if address else {"num_cpus": workers or os.cpu_count()}
        ray.init(**kw, include_dashboard=False, log_to_driver=False, runtime_env={"env_vars": {"OMP_NUM_THREADS": "1"}})
        started = True
    try:
        # a cell whose worker dies (killed, out of memory) is run again; its files resume it
        job = ray.remote(num_cpus=1, max_retries=3)(_cell_job)
        pending = [job.remote((cfg, c)) for c in todo]
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            took(ray.get(ready[0]))
    finally:
        if started:
            ray.shutdown()


def aggregate(cfg: ExperimentConfig) -> dict:
    """The table across the cells that finished: per variant, mean and 95% interval across scenes."""
    from ..evaluate.table import build_table, render_table
    from .summary import write_summary

    root = Path(cfg.out)
    by_variant: dict[str, list[dict]] = {}
    failed, times, degraded = [], [], []
    scored: list[dict] = []
    for c in plan_cells(cfg):
        d = root / c.key
        if RunDir(d).done.exists():
            done = RunDir(d).read_json(RunDir(d).done)
            ev = RunDir(d).read_json(Path(done["evaluation"]))
            by_variant.setdefault(ev["variant"], []).append(ev)
            scored.append({"scene": c.scene, "seed": c.seed, "variant": ev["variant"], "evaluation": ev})
            times.append({"key": c.key, **done["seconds"]})
            trace = RunDir(d / "run").trace
            if trace.exists():
                text = trace.read_text(errors="replace").splitlines()
                starts = sum('"event": "start"' in line for line in text)
                resumed = sum('"event": "resumed"' in line for line in text)
                if starts > 1:  # stopped and resumed: from its checkpoint, or as a new episode without one
                    degraded.append({"key": c.key, "segments": starts, "from_checkpoint": resumed})
        elif (d / "failed.json").exists():
            failed.append(json.loads((d / "failed.json").read_text()))
    tab = build_table(by_variant) if by_variant else {"variants": [], "aggregated": {}, "pairs": []}
    out = {
        "config": cfg.to_dict(),
        "cells": len(plan_cells(cfg)),
        "done": sum(len(v) for v in by_variant.values()),
        "failed": [{"key": f["key"], "error": f["error"]} for f in failed],
        "resumed": degraded,  # cells that were stopped and resumed (and how)
        "times": times,
        "aggregated": tab["aggregated"],
    }
    write_json(root / "aggregate.json", out)
    out["summary"] = write_summary(root, scored)["variants"]  # every variant on every present pair
    if by_variant:
        from ..safeio import atomic_write

        atomic_write(root / "table.md", render_table(tab, "md", with_paper=True))
        atomic_write(root / "table.tex", render_table(tab, "latex"))
        atomic_write(root / "table.csv", render_table(tab, "csv"))
    return out


def remove_cells(cfg: ExperimentConfig, cells: list[Cell]) -> None:
    """Delete the folders of ``cells`` (tests and tools that start cells anew)."""
    for c in cells:
        shutil.rmtree(Path(cfg.out) / c.key, ignore_errors=True)
