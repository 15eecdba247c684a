"""What the agent knows: its symbolic state, the problem's objects, and how anchors map to constants.

The state holds facts of the compiled learning domain. Objects enter it when an anchor is confirmed
(``has_type``), and leave it when the agent gives them up or when two anchors turn out to be one
object (a merge). Nothing here knows a domain's names: properties and the proximity predicate come
from the compiled domain.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..pddl.ast import Fact
from ..pddl.compiler import CompiledDomain

__all__ = ["Knowledge"]


@dataclass
class Knowledge:
    """The symbolic state ``s`` of Algorithm 1 and the bookkeeping that keeps it honest.

    Attributes:
        state: true facts of the learning domain (derived facts excluded).
        objects: constant -> type, the problem's objects.
        ignored: constants given up (unreachable, failing, looping).
        acted: (constant, property) -> the value the agent's own action set; it outranks beliefs.
        alias: merged constant -> the constant it was merged into (the anchorer's, shared).
    """

    c: CompiledDomain
    state: set[Fact] = field(default_factory=set)
    objects: dict[str, str] = field(default_factory=dict)
    ignored: set[str] = field(default_factory=set)
    acted: dict[tuple[str, str], bool] = field(default_factory=dict)
    alias: dict[str, str] = field(default_factory=dict)
    merges: list[tuple[str, str, int]] = field(default_factory=list)
    resets: int = 0

    @property
    def properties(self) -> set[str]:
        """The properties of the compiled pairs."""
        return set(self.c.properties)

    def resolve(self, const: str) -> str:
        """The constant a (possibly merged) constant now stands for."""
        seen = set()
        while const in self.alias and const not in seen:
            seen.add(const)
            const = self.alias[const]
        return const

    # --- objects ----------------------------------------------------------------------------------
    def add_object(self, const: str, type_name: str) -> None:
        """A confirmed anchor becomes an object of the problem: ``has_type(o, t)``."""
        self.objects[const] = type_name
        self.state.add(("has_type", const, self.c.type_const[type_name]))

    def ignore(self, const: str) -> None:
        """Give an object up: it leaves the problem with every fact about it."""
        self.ignored.add(const)
        self.objects.pop(const, None)
        self.state = {f for f in self.state if const not in f[1:]}

    def merge(self, keep: str, drop: str, iteration: int, keep_type: str | None = None) -> bool:
        """Two constants were one object: ``drop`` goes, ``keep`` stays. Returns True on a reset.

        When the agent knew or did something to the younger constant, what it believed of the
        object's properties is unknown again (the two may disagree); a younger one it knew nothing
        of (most often an anchor never confirmed, which a learned detector makes a few times a
        second) leaves the older's knowledge as it was.
        """
        self.merges.append((keep, drop, iteration))
        props = self.properties
        conflict = any(f[1] == drop for f in self.state if f[0] == "known" or f[0] in props) or any(
            k[0] == drop for k in self.acted
        )
        if drop in self.objects:
            self.objects.pop(drop)
            self.state = {f for f in self.state if drop not in f[1:]}
            if keep not in self.objects and keep not in self.ignored and keep_type is not None:
                self.add_object(keep, keep_type)
        if conflict:
            self.resets += 1
            self.state = {
                f for f in self.state if not (f[0] == "known" and f[1] == keep) and not (f[0] in props and f[1] == keep)
            }
            self.acted = {k: v for k, v in self.acted.items() if k[0] != keep}
        self.acted = {k: v for k, v in self.acted.items() if k[0] != drop}
        return conflict

    def sanitize(self) -> None:
        """Facts about constants that left the problem (merged, given up) go with them."""
        known = set(self.objects) | set(self.c.type_const.values()) | set(self.c.value_const.values())
        self.state = {f for f in self.state if all(a in known for a in f[1:])}

    # --- property values --------------------------------------------------------------------------
    def known_value(self, const: str, prop: str) -> bool | None:
        """The value of ``prop`` the agent knows for ``const`` (``known(o, p)`` / ``known(o, not_p)``)."""
        if ("known", const, self.c.value(prop, True)) in self.state:
            return True
        if ("known", const, self.c.value(prop, False)) in self.state:
            return False
        return None

    def set_by_action(self, const: str, prop: str, value: bool) -> None:
        """The agent's own action set (or found already set) the value: it knows it."""
        self.acted[(const, prop)] = value
        self.state.discard(("known", const, self.c.value(prop, not value)))
        self.state.add(("known", const, self.c.value(prop, value)))
        if value:
            self.state.add((prop, const))
        else:
            self.state.discard((prop, const))

    def revert(self, const: str, prop: str) -> None:
        """An action that did not happen: the property's value is unknown again."""
        self.acted.pop((const, prop), None)
        self.state.discard((prop, const))
        for pos in (True, False):
            self.state.discard(("known", const, self.c.value(prop, pos)))

    def believe(self, const: str, prop: str, value: bool) -> bool:
        """A classifier's belief sets ``prop(o)`` (never ``known``); not over a value the agent set."""
        if (const, prop) in self.acted or self.known_value(const, prop) is not None:
            return False
        if value:
            self.state.add((prop, const))
        else:
            self.state.discard((prop, const))
        return True

    # --- proximity --------------------------------------------------------------------------------
    def clear_near(self) -> None:
        """The agent moved: it is close to nothing it knows of."""
        self.state = {f for f in self.state if f[0] != self.c.close_to}

    def set_near(self, const: str) -> None:
        """The agent stands close to ``const`` (and, the predicate being exclusive, to nothing else)."""
        self.clear_near()
        if const in self.objects:
            self.state.add((self.c.close_to, const))

    def near(self, const: str) -> bool:
        """True when the proximity predicate holds for ``const``."""
        return (self.c.close_to, const) in self.state

    # --- the learning predicates ------------------------------------------------------------------
    def pair_done(self, type_name: str, prop: str) -> bool:
        """The pair's goal disjunct holds: learned, or explored for (per pair or per type)."""
        tc, vp, vn = self.c.type_const[type_name], self.c.value(prop, True), self.c.value(prop, False)
        if ("learned", tc, vp, vn) in self.state:
            return True
        if self.c.explored_for == "type":
            return ("explored_for", tc) in self.state
        return ("explored_for", tc, vp) in self.state or ("explored_for", tc, vn) in self.state

    def learned(self, type_name: str, prop: str) -> bool:
        """True when ``learned(t, p, not_p)`` holds: the pair's classifier was trained."""
        tc = self.c.type_const[type_name]
        return ("learned", tc, self.c.value(prop, True), self.c.value(prop, False)) in self.state

    def set_sufficient(self, type_name: str, prop: str, positive: bool, enough: bool) -> None:
        """The real count decides ``sufficient_obs(t, v)``; enough samples withdraw ``explored_for(t, v)``."""
        tc, v = self.c.type_const[type_name], self.c.value(prop, positive)
        f = ("sufficient_obs", tc, v)
        if enough:
            self.state.add(f)
            if self.c.explored_for == "pair":
                self.state.discard(("explored_for", tc, v))
        else:
            self.state.discard(f)

    def unset_explored(self, type_name: str) -> None:
        """A new object of the type was found: exploring for it is not finished."""
        tc = self.c.type_const[type_name]
        self.state = {f for f in self.state if not (f[0] == "explored_for" and f[1] == tc)}
