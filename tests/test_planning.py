import shutil
import subprocess
import time
from pathlib import Path

import pytest

from palop.pddl import Pair, parse_domain, parse_problem
from palop.planning import Plan, Timeout, Unsolvable, make_planner, validate_plan
from palop.errors import UnknownNameError

from helpers import compiled, random_state

TV = [Pair("television", "toggled")]
BACKENDS = [("palop", "fast"), ("fd", "fast"), ("fd", "paper"), ("fd-translate", "paper")]


def _tv(c, viewed=(), sufficient=(), tvs=1):
    tc = c.type_const["television"]
    objs = {f"tv{i}": "television" for i in range(tvs)}
    facts = {("has_type", o, tc) for o in objs}
    for pos in viewed:
        facts |= {("viewed", o, tc, c.value("toggled", pos)) for o in objs}
    for pos in sufficient:
        facts.add(("sufficient_obs", tc, c.value("toggled", pos)))
    return c.problem(objs, facts)


def _solve(backend, c, p):
    r = make_planner(backend).plan(c.domain, p, 60)
    assert isinstance(r, Plan), r
    validate_plan(c.domain, p, r.steps)
    return c.map_plan(r.steps)


@pytest.mark.parametrize("backend,encoding", BACKENDS)
def test_paper_tv_example(backend, encoding):
    c = compiled(encoding, TV)
    steps = _solve(backend, c, _tv(c))
    names = [s.name for s in steps]
    assert "explore_for" not in names
    assert len(steps) == 6, steps
    assert names[0] == "go_close_to" and names[-1] == "train"
    assert sorted(names[1:5]) == ["observe", "observe", "toggle_off", "toggle_on"]
    assert steps[-1].args == ("television", "toggled", "not_toggled")


@pytest.mark.parametrize("backend,encoding", BACKENDS)
def test_explore_when_every_tv_viewed_or_none_known(backend, encoding):
    c = compiled(encoding, TV)
    steps = _solve(backend, c, _tv(c, viewed=(True,)))
    assert [s.name for s in steps] == ["explore_for"]
    steps = _solve(backend, c, _tv(c, tvs=0))
    assert [s.name for s in steps] == ["explore_for"]


@pytest.mark.parametrize("backend,encoding", BACKENDS)
def test_never_explore_while_an_unviewed_tv_is_known(backend, encoding):
    c = compiled(encoding, TV)
    for tvs in (1, 3):
        steps = _solve(backend, c, _tv(c, tvs=tvs))
        assert "explore_for" not in [s.name for s in steps]
    # viewed for one value, the other value still observable: no exploring either
    c2 = compiled(encoding, TV)
    tc = c2.type_const["television"]
    p = c2.problem({"tv0": "television", "tv1": "television"},
                   {("has_type", "tv0", tc), ("has_type", "tv1", tc), ("viewed", "tv0", tc, c2.value("toggled", True))})
    assert "explore_for" not in [s.name for s in _solve(backend, c2, p)]


def test_all_pairs_many_objects_every_backend_agrees_on_validity():
    c = compiled("fast")
    objs, facts = random_state(c, 30, 7)
    p = c.problem(objs, facts)
    for b in ("palop", "fd"):
        r = make_planner(b).plan(c.domain, p, 60)
        assert isinstance(r, Plan)
        validate_plan(c.domain, p, r.steps)


def test_incremental_cache_is_reused_and_state_only_changes_are_cheap():
    c = compiled("fast")
    objs, facts = random_state(c, 40, 3)
    pl = make_planner("palop")
    # the agenda's time cap (1 s) falls back to search on a loaded machine, which plans otherwise: the
    # test is about the caches, so the agenda gets the whole time
    pl.agenda_max_s = 60.0
    r1 = pl.plan(c.domain, c.problem(objs, facts), 60)
    g = pl.stats["schema_groundings"]
    # apply the first step and replan: no new grounding
    from palop.planning.validate import simulate
    p1 = c.problem(objs, facts)
    s1 = simulate(c.domain, p1, r1.steps[:1])
    p2 = type(p1)(p1.name, p1.domain_name, p1.objects, s1, p1.goal)
    r2 = pl.plan(c.domain, p2, 60)
    validate_plan(c.domain, p2, r2.steps)
    assert pl.stats["schema_groundings"] == g
    assert len(r2) == len(r1) - 1


UNSOLVABLE_D = """(define (domain u) (:requirements :strips)
  (:predicates (a) (b)) (:action x :parameters () :precondition (a) :effect (b)))"""
UNSOLVABLE_P = "(define (problem q) (:domain u) (:init) (:goal (b)))"


@pytest.mark.parametrize("backend", ["palop", "fd", "fd-translate"])
def test_unsolvable(backend):
    d = parse_domain(UNSOLVABLE_D)
    r = make_planner(backend).plan(d, parse_problem(UNSOLVABLE_P, domain=d), 20)
    assert isinstance(r, Unsolvable)


def _hard():
    # a binary counter: the only plan to set every bit has 2^n - 1 steps
    n = 22
    preds = " ".join(f"(b{i})" for i in range(n))
    acts = []
    for i in range(n):
        pre = " ".join(f"(b{j})" for j in range(i))
        dl = " ".join(f"(not (b{j}))" for j in range(i))
        acts.append(f"(:action inc{i} :parameters () :precondition (and (not (b{i})) {pre}) :effect (and (b{i}) {dl}))")
    d = parse_domain(f"(define (domain h) (:requirements :strips :negative-preconditions) (:predicates {preds}) {' '.join(acts)})")
    p = parse_problem(f"(define (problem h) (:domain h) (:init) (:goal (and {' '.join(f'(b{i})' for i in range(n))})))",
                      domain=d)
    return d, p


@pytest.mark.parametrize("backend", ["fd", "fd-translate", "palop"])
def test_timeout_kills_the_process_group(backend):
    d, p = _hard()
    t0 = time.perf_counter()
    r = make_planner(backend).plan(d, p, 0.5)
    # a hang check, not a timing test: unbounded, the 2^22-step plan would take hours (a loaded
    # shared machine took 12.6 s once for the in-process translator)
    assert time.perf_counter() - t0 < 60
    assert isinstance(r, Timeout), r
    if shutil.which("pgrep"):
        time.sleep(0.2)
        left = subprocess.run(["pgrep", "-f", "builds/release/bin/downward"], capture_output=True,
                              text=True).stdout.strip()
        assert left == "", f"Fast Downward processes left running: {left}"


def test_unknown_planner_suggests():
    with pytest.raises(UnknownNameError) as e:
        make_planner("fd-translat")
    assert "did you mean 'fd-translate'" in str(e.value)


BENCH = Path(__file__).resolve().parents[2] / "shared" / "pddl-bench"


def test_an_alarm_as_the_translation_ends_is_harmless(monkeypatch):
    """SIGALRM delivered just as FD's translator returns is handled after the timer is disarmed.

    It must neither raise out of the planner nor leave its handler installed (a later alarm would
    then fire anywhere in the process): simulated by handling the signal right after the disarm.
    """
    import signal

    from palop.planning import fast_downward as fdm

    monkeypatch.setattr(fdm, "_translate", lambda d, p: "SAS")
    real = signal.setitimer

    def setitimer(which, seconds, *rest):
        out = real(which, 0)  # never arm for real
        handler = signal.getsignal(signal.SIGALRM)
        if seconds == 0 and callable(handler):
            handler(signal.SIGALRM, None)  # the signal that was pending when the timer was disarmed
        return out

    monkeypatch.setattr(signal, "setitimer", setitimer)
    before = signal.getsignal(signal.SIGALRM)
    assert fdm._translate_in_process("domain.pddl", "problem.pddl", 5.0) == "SAS"
    assert signal.getsignal(signal.SIGALRM) is before


def test_an_alarm_outside_the_translators_code_is_not_spent_there(monkeypatch):
    """SIGALRM handled in a gc callback (test tools install them; it swallows what it raises) must
    not be spent there: the handler tries again shortly and raises in the translator's own code."""
    import signal
    import sys

    from palop.planning import fast_downward as fdm

    calls, swallowed = [], []
    real = signal.setitimer
    monkeypatch.setattr(signal, "setitimer", lambda which, seconds, *rest: calls.append(seconds) or real(which, 0))

    def callback(handler):  # a frame of neither the translator nor _translate, as a gc callback's
        try:
            handler(signal.SIGALRM, sys._getframe())
        except fdm._TranslateTimeout:
            swallowed.append(True)

    def translate(d, p):
        handler = signal.getsignal(signal.SIGALRM)
        callback(handler)
        assert not swallowed and calls[-1] == 0.005  # not raised there; the timer set again, soon
        handler(signal.SIGALRM, sys._getframe())  # in the translator's code: the time is up
        return "SAS"

    monkeypatch.setattr(fdm, "_translate", translate)
    assert fdm._translate_in_process("domain.pddl", "problem.pddl", 5.0) is None


def test_each_grounding_stage_stops_soon_after_its_deadline():
    """A passed deadline stops grounding, relevance and the SAS+ text after a small share of their work.

    The share is measured against the same stage run without a deadline, side by side, so a busy
    machine slows both alike; stages that checked their deadline too rarely overran a 0.05 s limit
    by seconds under load.
    """
    from palop.planning.grounding import GroundingTimeout, _ground_action, _relevant, static_predicates, strips_goal
    from palop.planning.sas import SasTask
    from palop.pddl.semantics import Universe

    c = compiled("fast")
    objs, facts = random_state(c, 1500, seed=3)
    prob = c.problem(objs, facts)
    sp = static_predicates(c.domain)
    stat = frozenset(f for f in prob.init if f[0] in sp)
    u = Universe(c.domain, prob.objects)
    goal = strips_goal(prob.goal)
    per_schema = {a.name: _ground_action(a, u, stat, sp) for a in c.domain.actions.values()}
    big = max(per_schema, key=lambda n: len(per_schema[n]))
    acts = [g for got in per_schema.values() for g in got]
    rel = _relevant(acts, goal)
    assert len(per_schema[big]) > 2000 and len(rel) > 5000  # the stages have work to stop

    stages = {
        "grounding": lambda d: _ground_action(c.domain.actions[big], u, stat, sp, d),
        "relevance": lambda d: _relevant(acts, goal, d),
        "sas": lambda d: SasTask(rel, goal, d),
    }
    for name, run in stages.items():
        t = time.perf_counter()
        run(float("inf"))
        whole = time.perf_counter() - t
        t = time.perf_counter()
        with pytest.raises(GroundingTimeout):
            run(time.perf_counter())
        stopped = time.perf_counter() - t
        assert stopped < 0.2 * whole, (name, stopped, whole)


@pytest.mark.parametrize("planner", ["palop", "fd", "fd-translate"])
def test_every_time_limit_is_kept_on_foreign_and_learning_tasks(planner):
    """A limit too short for the task: the planner answers within the limit + 0.5 s, whatever the stage."""
    import time

    from palop.pddl import read_domain, read_problem
    from palop.planning import Plan, Timeout, make_planner

    cases = []
    if (BENCH / "freecell").is_dir():
        d = read_domain(BENCH / "freecell" / "domain.pddl")
        cases.append((d, read_problem(BENCH / "freecell" / "task03.pddl", d)))
    from helpers import compiled, random_state

    c = compiled("fast")
    objs, facts = random_state(c, 1500, seed=3)  # grounding alone takes longer than the limit
    cases.append((c.domain, c.problem(objs, facts)))
    for dom, prob in cases:
        pl = make_planner(planner)
        for limit in (0.05, 0.3):
            t = time.perf_counter()
            r = pl.plan(dom, prob, limit)
            took = time.perf_counter() - t
            assert isinstance(r, (Plan, Timeout))
            assert took <= limit + 0.5, (planner, limit, took, r)
        pl.close()


@pytest.mark.parametrize("planner", ["fd", "fd-translate"])
def test_the_time_limit_covers_writing_the_task(planner, monkeypatch):
    """Writing the PDDL files counts against the limit: a task whose writing takes longer than the
    limit gets Timeout at once (before: the translator and search got the whole limit after it)."""
    import palop.planning.fast_downward as fdm

    d = parse_domain(UNSOLVABLE_D.replace(":precondition (a) ", ""))
    p = parse_problem(UNSOLVABLE_P, domain=d)
    pl = make_planner(planner)
    assert isinstance(pl.plan(d, p, 30.0), Plan)
    write = fdm.write_problem

    def slow(problem):
        time.sleep(0.4)
        return write(problem)

    monkeypatch.setattr(fdm, "write_problem", slow)
    t = time.perf_counter()
    r = pl.plan(d, p, 0.3)
    took = time.perf_counter() - t
    assert isinstance(r, Timeout) and took < 0.4 + 0.25, (r, took)
    pl.close()


def test_the_translator_runs_with_the_callers_objects_frozen_out_of_the_collector(monkeypatch):
    """A full garbage collection of a big process cannot be interrupted by the alarm: the objects
    that existed before the translation are frozen while it runs (so a collection scans only what
    the translator made) and unfrozen after, whether it finished or ran out of time."""
    import gc

    import palop.planning.fast_downward as fdm

    d = parse_domain(UNSOLVABLE_D.replace(":precondition (a) ", ""))
    p = parse_problem(UNSOLVABLE_P, domain=d)
    seen = []
    translate = fdm._translate

    def spy(domain_file, problem_file):
        seen.append(gc.get_freeze_count())
        return translate(domain_file, problem_file)

    monkeypatch.setattr(fdm, "_translate", spy)
    assert gc.get_freeze_count() == 0
    assert isinstance(make_planner("fd-translate").plan(d, p, 30.0), Plan)
    assert seen and seen[-1] > 0 and gc.get_freeze_count() == 0

    def slow(domain_file, problem_file):
        seen.append(gc.get_freeze_count())
        while True:
            translate(domain_file, problem_file)

    monkeypatch.setattr(fdm, "_translate", slow)
    assert isinstance(make_planner("fd-translate").plan(d, p, 0.2), Timeout)
    assert seen[-1] > 0 and gc.get_freeze_count() == 0


def test_palops_fast_path_plans_with_the_callers_objects_frozen_out_of_the_collector(monkeypatch):
    """The same for palop's own grounding and search, which keep the limit between steps: a full
    collection there (measured: over a second in a process with torch and 2 M objects) is what
    overran a 0.3 s limit; the caller's objects are frozen while it plans, and unfrozen after."""
    import gc

    from helpers import compiled, random_state

    import palop.planning.incremental as inc

    c = compiled("fast")
    objs, facts = random_state(c, 40, seed=3)
    seen = []
    task = inc.IncrementalPlanner.task

    def spy(self, *a, **kw):
        seen.append(gc.get_freeze_count())
        return task(self, *a, **kw)

    monkeypatch.setattr(inc.IncrementalPlanner, "task", spy)
    assert gc.get_freeze_count() == 0
    pl = make_planner("palop")
    pl.plan(c.domain, c.problem(objs, facts), 30.0)
    assert seen and seen[-1] > 0 and gc.get_freeze_count() == 0
    gc.freeze()  # a caller's own freeze is left alone
    try:
        before = gc.get_freeze_count()
        pl.plan(c.domain, c.problem(objs, facts), 30.0)
        assert gc.get_freeze_count() == before
    finally:
        gc.unfreeze()
    pl.close()
