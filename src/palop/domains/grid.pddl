;; palop's grid-world base domain: lamps, crates and vases in a room of the grid environment.
;; Its names are its own (no household name): the proximity predicate is `near`, reached by
;; `approach`; lamps are switched on and off, crates unlatched and latched, crates and vases
;; painted and scrubbed. Preconditions on properties are closed-world guesses, as in household.
(define (domain grid)
  (:requirements :strips :typing :negative-preconditions :conditional-effects)
  (:types thing - object
    lamp paintable - thing
    crate vase - paintable)
  (:predicates
    (near ?o - thing)
    (lit ?o - lamp)
    (opened ?o - crate)
    (painted ?o - paintable))

  ;; Stand where ?o can be seen and touched; the agent is near one thing at a time.
  (:action approach
    :parameters (?o - thing)
    :precondition (not (near ?o))
    :effect (and (forall (?x - thing) (when (near ?x) (not (near ?x))))
                 (near ?o)))

  (:action switch_on
    :parameters (?o - lamp)
    :precondition (and (near ?o) (not (lit ?o)))
    :effect (lit ?o))

  (:action switch_off
    :parameters (?o - lamp)
    :precondition (and (near ?o) (lit ?o))
    :effect (not (lit ?o)))

  (:action unlatch
    :parameters (?o - crate)
    :precondition (and (near ?o) (not (opened ?o)))
    :effect (opened ?o))

  (:action latch
    :parameters (?o - crate)
    :precondition (and (near ?o) (opened ?o))
    :effect (not (opened ?o)))

  (:action paint
    :parameters (?o - paintable)
    :precondition (and (near ?o) (not (painted ?o)))
    :effect (painted ?o))

  (:action scrub
    :parameters (?o - paintable)
    :precondition (and (near ?o) (painted ?o))
    :effect (not (painted ?o)))
)
