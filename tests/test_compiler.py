import pytest

from palop.errors import ConfigError, LearnabilityError, NameClashError
from palop.pddl import Pair, compile_learning_domain, parse_domain, write_domain
from palop.pddl.semantics import Universe, holds
from palop.planning import validate_plan
from palop.planning.validate import simulate

from helpers import BASE, PAIRS, compiled, random_state

TV = [Pair("television", "toggled")]


def test_paper_38_pairs_and_added_names():
    assert len(PAIRS) == 38 and len({p.type for p in PAIRS}) == 32
    for enc in ("fast", "paper"):
        c = compiled(enc)
        for p in ("has_type", "known", "viewed", "sufficient_obs", "learned", "explored_for"):
            assert p in c.domain.predicates
        for a in ("observe", "explore_for", "train"):
            assert a in c.domain.actions
        assert c.domain.predicates["explored_for"].arity == 2
    assert compiled("paper").type_const["cup"] == "cup" and compiled("fast").type_const["cup"] == "t_cup"
    assert compiled("paper").value("dirty", False) == "not_dirty"
    assert compiled("fast").value("dirty", False) == "p_not_dirty"
    assert compiled("paper", explored_for="type").domain.predicates["explored_for"].arity == 1


def test_known_effects_added_both_ways():
    c = compiled("paper")
    eff = write_domain(c.domain).split("(:action toggle_on")[1].split("(:action")[0]
    assert "(known ?o toggled)" in eff and "(not (known ?o not_toggled))" in eff
    eff = write_domain(c.domain).split("(:action toggle_off")[1].split("(:action")[0]
    assert "(known ?o not_toggled)" in eff and "(not (known ?o toggled))" in eff


def test_learnability_error_names_pair_and_what_is_missing():
    text = write_domain(BASE).replace("(:action close\n", "(:action shut_not_really\n").replace(
        ":effect (not (is_open ?o)))", ":effect (and))")
    d = parse_domain(text)
    with pytest.raises(LearnabilityError) as e:
        compile_learning_domain(d, [Pair("fridge", "is_open"), Pair("cup", "dirty"), Pair("cup", "is_open"),
                                    Pair("spaceship", "dirty")])
    got = {(t, p): why for t, p, why in e.value.problems}
    assert "false" in got[("fridge", "is_open")] and "true" not in got[("fridge", "is_open")]
    assert "true or false" in got[("cup", "is_open")]
    assert "not declared" in got[("spaceship", "dirty")]
    assert ("cup", "dirty") not in got


def test_name_clash():
    text = write_domain(BASE).replace("(filled ?o - item))", "(filled ?o - item)\n    (known ?o - item))")
    with pytest.raises(NameClashError) as e:
        compile_learning_domain(parse_domain(text), TV)
    assert ("predicate", "known") in e.value.clashes
    with pytest.raises(ConfigError):
        compile_learning_domain(BASE, TV, encoding="nope")


def _to_paper(cf, cp, steps):
    """A fast-encoding plan in the paper encoding's names."""
    out = []
    for s in cf.map_plan(steps):
        if s.kind == "learning":
            # map_plan names learning arguments as the base domain does: the paper's constants
            out.append((s.name, s.args))
        else:
            out.append((s.name, s.args))
    return out


def _paper_state(cf, cp, facts):
    ren = {**{v: k for k, v in cf.type_const.items()}, **cf.value_names()}
    return {(f[0], *(ren.get(x, x) for x in f[1:])) for f in facts}


@pytest.mark.parametrize("mode", ["pair", "type"])
def test_encodings_agree_on_generated_states(mode):
    from palop.planning import make_planner, Plan

    pairs = [Pair("cup", "dirty"), Pair("cup", "filled"), Pair("laptop", "is_open"), Pair("laptop", "toggled"),
             Pair("fridge", "is_open")]
    cf, cp = compiled("fast", pairs, mode), compiled("paper", pairs, mode)
    planner = make_planner("palop")
    for seed in range(40):
        objs, facts = random_state(cf, 1 + seed % 5, seed)
        pf = cf.problem(objs, facts)
        pp = cp.problem(objs, _paper_state(cf, cp, facts))
        uf, up = Universe(cf.domain, pf.objects), Universe(cp.domain, pp.objects)
        # the same learning actions are applicable, and the goals agree
        for pair in pairs:
            for pos in (True, False):
                bf = {"?t": cf.type_const[pair.type], "?v": cf.value(pair.prop, pos)}
                bp = {"?t": pair.type, "?v": cp.value(pair.prop, pos)}
                assert holds(cf.domain.actions["explore_for"].precondition, pf.init, bf, uf) == \
                    holds(cp.domain.actions["explore_for"].precondition, pp.init, bp, up), (seed, pair, pos)
        r = planner.plan(cf.domain, pf, 30)
        assert isinstance(r, Plan), (seed, r)
        validate_plan(cf.domain, pf, r.steps)
        # the fast plan, mapped back, is a valid plan of the paper encoding
        validate_plan(cp.domain, pp, _to_paper(cf, cp, r.steps))


def test_type_keyed_explored_for_finishes_every_pair_of_the_type():
    pairs = [Pair("laptop", "is_open"), Pair("laptop", "toggled")]
    for mode, ok in (("type", True), ("pair", False)):
        c = compiled("paper", pairs, mode)
        objs = {"laptop0": "laptop"}
        facts = {("has_type", "laptop0", "laptop"), ("viewed", "laptop0", "laptop", "is_open")}
        p = c.problem(objs, facts)
        plan = [("explore_for", ("laptop", "is_open"))]
        if ok:
            validate_plan(c.domain, p, plan)
        else:
            state = simulate(c.domain, p, plan)
            assert not holds(c.goal, state, {}, Universe(c.domain, p.objects))
