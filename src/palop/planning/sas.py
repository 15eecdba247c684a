"""Write a grounded STRIPS task as Fast Downward's SAS+ text, one binary variable an atom.

The variables, goal and operators are kept as text between calls; only the initial state is
written anew, which is what makes replanning cheap.
"""

from __future__ import annotations

import time

from ..pddl.ast import Fact
from .grounding import GroundAction, GroundingTimeout

__all__ = ["SasTask"]


def _atom_name(f: Fact) -> str:
    return f"{f[0]}({', '.join(f[1:])})"


class SasTask:
    """SAS+ text for ``actions`` and ``goal``; value 0 means the atom holds, 1 that it does not."""

    def __init__(self, actions: list[GroundAction], goal: list[Fact], deadline: float = float("inf")) -> None:
        """Raises GroundingTimeout after ``deadline`` (checked every 1024 operators)."""
        atoms: dict[Fact, int] = {}
        for i, a in enumerate(actions):
            if i % 1024 == 1023 and time.perf_counter() > deadline:
                raise GroundingTimeout("SAS+ variables")
            for f in (*a.pre_pos, *a.pre_neg, *a.add, *a.delete):
                atoms.setdefault(f, len(atoms))
        for f in goal:
            atoms.setdefault(f, len(atoms))
        self.atoms = atoms
        self.actions = actions
        self.goal_unreachable = False
        head = ["begin_version\n3\nend_version\nbegin_metric\n0\nend_metric", str(len(atoms))]
        for f in atoms:
            name = _atom_name(f)
            head.append(f"begin_variable\nvar{atoms[f]}\n-1\n2\nAtom {name}\nNegatedAtom {name}\nend_variable")
        head.append("0")
        self.head = "\n".join(head) + "\n"
        tail = ["begin_goal", str(len(goal))] + [f"{atoms[f]} 0" for f in goal] + ["end_goal", str(len(actions))]
        for i, a in enumerate(actions):
            if i % 1024 == 1023 and time.perf_counter() > deadline:
                raise GroundingTimeout("SAS+ text")
            pre: dict[int, int] = {atoms[f]: 0 for f in a.pre_pos}
            for f in a.pre_neg:
                v = atoms[f]
                if pre.get(v) == 0:  # p and not p: never applicable
                    pre = {}
                    break
                pre[v] = 1
            eff: dict[int, int] = {atoms[f]: 1 for f in a.delete}
            eff.update({atoms[f]: 0 for f in a.add})
            prevail = [f"{v} {x}" for v, x in pre.items() if v not in eff]
            effects = [f"0 {v} {pre.get(v, -1)} {x}" for v, x in eff.items()]
            tail += [
                "begin_operator",
                f"a{i}",
                str(len(prevail)),
                *prevail,
                str(len(effects)),
                *effects,
                "1",
                "end_operator",
            ]
        tail.append("0")
        self.tail = "\n".join(tail) + "\n"

    def text(self, init: frozenset[Fact] | set[Fact]) -> str:
        """The SAS task with ``init`` as its initial state, for the search binary."""
        state = "\n".join("0" if f in init else "1" for f in self.atoms)
        return f"{self.head}begin_state\n{state}\nend_state\n{self.tail}"

    def step(self, op_name: str) -> tuple[str, tuple[str, ...]]:
        a = self.actions[int(op_name[1:])]
        return a.name, a.args
