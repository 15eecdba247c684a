"""Fast Downward from the ``up-fast-downward`` wheel: the driver, the translator, the search."""

from __future__ import annotations

import io
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Collection
from contextlib import redirect_stdout
from pathlib import Path

from ..errors import MissingDependencyError, PlannerError
from ..pddl.ast import Domain, Problem
from ..pddl.normalize import base_action_name, expand_either
from ..pddl.writer import write_domain, write_problem
from .base import Plan, Planner, PlanResult, Step, Timeout, Unsolvable, collector_frozen

__all__ = [
    "fd_root",
    "search_binary",
    "run_search",
    "parse_plan",
    "FastDownwardCLI",
    "FastDownwardTranslate",
    "FF_LAZY",
    "LAMA_FIRST",
]

FF_LAZY = ["--search", "let(hff, ff(), lazy_greedy([hff], preferred=[hff], reopen_closed=false))"]
LAMA_FIRST = [
    "--search",
    "let(hlm, eval_modify_costs(landmark_sum(lm_factory=lm_reasonable_orders_hps(lm_rhw()),pref=false),"
    "cost_type=one),let(hff, eval_modify_costs(ff(),cost_type=one),"
    "lazy_greedy([hff,hlm],preferred=[hff,hlm],cost_type=one,reopen_closed=false)))",
]

_UNSOLVABLE_CODES = {10, 11, 12}  # translate unsolvable, search unsolvable, search unsolved (complete)


def fd_root() -> Path:
    """Where the up-fast-downward wheel keeps Fast Downward (found without importing it)."""
    import importlib.util

    # find the wheel without importing it (its __init__ imports unified-planning)
    spec = importlib.util.find_spec("up_fast_downward")
    if spec is None or not spec.submodule_search_locations:
        raise MissingDependencyError("Fast Downward is missing: pip install up-fast-downward")
    return Path(list(spec.submodule_search_locations)[0]) / "downward"


def search_binary() -> Path:
    """Fast Downward's search binary, or a clear error naming the reinstall."""
    b = fd_root() / "builds" / "release" / "bin" / "downward"
    if not b.exists():
        raise MissingDependencyError(
            f"Fast Downward's search binary is missing at {b}: pip install --force-reinstall up-fast-downward"
        )
    return b


def _run(cmd: list[str], timeout: float, stdin: str | None = None, cwd: str | None = None) -> tuple[int, str] | None:
    """Run ``cmd`` in its own process group; kill the whole group on timeout (None)."""
    p = subprocess.Popen(
        cmd,
        stdin=subprocess.PIPE if stdin is not None else subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        cwd=cwd,
        start_new_session=True,
    )
    try:
        out, _ = p.communicate(stdin, timeout=max(timeout, 0.01))
    except subprocess.TimeoutExpired:
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        p.communicate()
        return None
    return p.returncode, out


def parse_plan(text: str, actions: Collection[str] | None = None) -> list[Step]:
    """Steps from a plan file's text (comments and costs skipped).

    With ``actions`` (the domain's action names), a name that is not one of them is a copy made by
    :func:`~palop.pddl.normalize.expand_either` and is mapped back to its action.
    """
    steps = []
    for line in text.splitlines():
        line = line.strip()
        if not line.startswith("("):
            continue
        words = line.strip("()").split()
        name = words[0]
        if actions is not None and name not in actions:
            name = base_action_name(name)
        steps.append((name, tuple(words[1:])))
    return steps


def run_search(sas: str, timeout: float, options: list[str] | None = None) -> tuple[str, list[str] | str]:
    """Run the search binary on SAS text: ('plan', lines) | ('unsolvable', msg) | ('timeout', '')."""
    with tempfile.TemporaryDirectory(prefix="palop-fd-") as tmp:
        plan_file = os.path.join(tmp, "plan")
        got = _run(
            [str(search_binary()), *(options or FF_LAZY), "--internal-plan-file", plan_file],
            timeout,
            stdin=sas,
            cwd=tmp,
        )
        if got is None:
            return "timeout", ""
        code, out = got
        if code == 0 and os.path.exists(plan_file):
            return "plan", Path(plan_file).read_text().splitlines()
        if code in _UNSOLVABLE_CODES:
            return "unsolvable", "search space exhausted"
        raise PlannerError(f"Fast Downward search failed (exit {code}): {out[-2000:]}")


class FastDownwardCLI(Planner):
    """The Fast Downward driver (translate + search) as a subprocess, files in a temp dir."""

    name = "fd"

    def __init__(self, alias: str = "lama-first") -> None:
        self.alias = alias

    def plan(self, domain: Domain, problem: Problem, timeout: float = 60.0) -> PlanResult:
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory(prefix="palop-fd-") as tmp:
            Path(tmp, "domain.pddl").write_text(write_domain(expand_either(domain)))
            Path(tmp, "problem.pddl").write_text(write_problem(problem))
            left = timeout - (time.perf_counter() - t0)  # the limit covers writing the task too
            if left <= 0:
                return Timeout(time.perf_counter() - t0, self.name)
            cmd = [
                sys.executable,
                str(fd_root() / "fast-downward.py"),
                "--alias",
                self.alias,
                "--plan-file",
                "plan",
                "domain.pddl",
                "problem.pddl",
                "--translate-options",
                "--condition-normalization-strategy",
                "axiomatize_disjunctions",
            ]
            got = _run(cmd, left, cwd=tmp)
            dt = time.perf_counter() - t0
            if got is None:
                return Timeout(dt, self.name)
            code, out = got
            plan_file = Path(tmp, "plan")
            if code == 0 and plan_file.exists():
                return Plan(tuple(parse_plan(plan_file.read_text(), domain.actions)), self.name, dt)
            if code in _UNSOLVABLE_CODES:
                return Unsolvable(f"Fast Downward: no plan (exit {code})", self.name, dt)
            if code in (21, 23, 24):  # translate / search out of time (FD's exit codes)
                return Timeout(dt, self.name)
            raise PlannerError(f"Fast Downward failed (exit {code}):\n{out[-3000:]}")


class _TranslateTimeout(BaseException):
    """The translator's time is up (a BaseException: the translator's own ``except Exception`` must not
    swallow it)."""


def _translate_in_process(domain_file: str, problem_file: str, timeout: float) -> str | None:
    """Run FD's translator in this process and return the SAS text (None on timeout).

    The time limit is enforced with SIGALRM, which only the main thread can receive; in
    another thread the translation runs unbounded. The objects that exist before the translation
    are frozen out of the garbage collector while it runs: a full collection of a big process (a
    test session, an agent with torch loaded) cannot be interrupted and would overrun the limit.
    """
    import threading

    t0 = time.perf_counter()
    from fast_downward.translate import main as _fdmain  # noqa: F401  (imported before the clock starts)

    timeout -= time.perf_counter() - t0
    if timeout <= 0:
        return None
    main = threading.current_thread() is threading.main_thread()
    armed = [main]
    if main:

        def _alarm(signum, frame):
            # a signal that arrived just as the translation ended is handled after the timer is
            # disarmed (Python runs handlers between bytecodes): it must neither raise nor re-arm
            if not armed[0]:
                return
            if not _in_translator(frame):
                # elsewhere (a gc callback, which swallows what it raises; the standard library):
                # try again in a moment, where the translator's own code runs
                signal.setitimer(signal.ITIMER_REAL, 0.005)
                return
            # raised in the translator's code; should something there swallow it, the timer fires again
            signal.setitimer(signal.ITIMER_REAL, 0.05)
            raise _TranslateTimeout()

        old = signal.signal(signal.SIGALRM, _alarm)
        signal.setitimer(signal.ITIMER_REAL, max(timeout, 0.001))
    try:
        with collector_frozen():
            return _translate(domain_file, problem_file)
    except _TranslateTimeout:
        return None
    finally:
        armed[0] = False  # first, before any call (Python runs signal handlers at calls and jumps)
        if main:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, old)


def _in_translator(frame) -> bool:
    """True when the interrupted frame is the translator's code (FD's ``translate`` package, or
    ``_translate`` here): a raise there unwinds to ``_translate_in_process``. A gc callback that runs
    inside the translation (test tools install them) would swallow it instead."""
    if frame is None:
        return True
    name = frame.f_code.co_filename
    return frame.f_code is _translate.__code__ or f"fast_downward{os.sep}translate" in name


def _translate(domain_file: str, problem_file: str) -> str:
    from fast_downward.translate import main as fdmain  # noqa: F401  (sets up its modules)
    from fast_downward.translate import normalize, options, pddl_parser

    options.set_options(
        [
            domain_file,
            problem_file,
            "--sas-file",
            os.devnull,
            "--condition-normalization-strategy",
            "axiomatize_disjunctions",
        ]
    )
    buf = io.StringIO()
    with redirect_stdout(io.StringIO()):
        task = pddl_parser.open(domain_filename=domain_file, problem_filename=problem_file)
        normalize.normalize(task)
        sas_task = fdmain.pddl_to_sas(task)
    sas_task.output(buf)
    return buf.getvalue()


class FastDownwardTranslate(Planner):
    """FD's translator in-process, its SAS piped to the search binary (no driver, no files for SAS)."""

    name = "fd-translate"

    def __init__(self, search: list[str] | None = None) -> None:
        self.search = search or LAMA_FIRST

    def plan(self, domain: Domain, problem: Problem, timeout: float = 60.0) -> PlanResult:
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory(prefix="palop-fdt-") as tmp:
            df, pf = os.path.join(tmp, "domain.pddl"), os.path.join(tmp, "problem.pddl")
            Path(df).write_text(write_domain(expand_either(domain)))
            Path(pf).write_text(write_problem(problem))
            # the limit covers writing the task too (a big learning task takes a while to write)
            sas = _translate_in_process(df, pf, timeout - (time.perf_counter() - t0))
        if sas is None:
            return Timeout(time.perf_counter() - t0, self.name)
        left = timeout - (time.perf_counter() - t0)
        if left <= 0:
            return Timeout(time.perf_counter() - t0, self.name)
        kind, got = run_search(sas, left, self.search)
        dt = time.perf_counter() - t0
        if kind == "timeout":
            return Timeout(dt, self.name)
        if kind == "unsolvable":
            return Unsolvable(str(got), self.name, dt)
        return Plan(tuple(parse_plan("\n".join(got), domain.actions)), self.name, dt)
