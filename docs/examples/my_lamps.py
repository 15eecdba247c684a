"""Bring your own domain and environment: the same agent learns with your names for everything."""
from pathlib import Path

import palop
from palop.envs.grid import GridEnv

DOMAIN = """
(define (domain lamps)
  (:requirements :strips :typing :negative-preconditions :conditional-effects)
  (:types lamp crate - object)
  (:predicates (at ?o - object) (glowing ?o - lamp) (ajar ?o - crate))
  (:action walk_to :parameters (?o - object) :precondition (not (at ?o))
    :effect (and (forall (?x - object) (when (at ?x) (not (at ?x)))) (at ?o)))
  (:action light :parameters (?o - lamp) :precondition (and (at ?o) (not (glowing ?o))) :effect (glowing ?o))
  (:action douse :parameters (?o - lamp) :precondition (and (at ?o) (glowing ?o)) :effect (not (glowing ?o)))
  (:action pry :parameters (?o - crate) :precondition (and (at ?o) (not (ajar ?o))) :effect (ajar ?o))
  (:action shut :parameters (?o - crate) :precondition (and (at ?o) (ajar ?o)) :effect (not (ajar ?o))))
"""


class LampWorld(GridEnv):
    """The grid world driven through the domain's own action names (its binding)."""

    binding = {"light": {"action": "SwitchOn"}, "douse": {"action": "SwitchOff"},
               "pry": {"action": "Unlatch"}, "shut": {"action": "Latch"}}
    names = {"lit": "glowing", "opened": "ajar"}  # the world's property names -> the domain's

    def object_properties(self, index):  # the label audit reads the truth in the domain's names
        t, props = super().object_properties(index)
        return t, {self.names.get(p, p): v for p, v in props.items()}


Path("lamps.pddl").write_text(DOMAIN)
summary = palop.learn_properties("lamps.pddl", "lamp:glowing,crate:ajar", env=LampWorld("grid_1"),
                                 out="runs/lamps", close_to="at", classifier="none", iterations=400)
print("learned", summary["learned"], "label accuracy", summary["label_accuracy"])
