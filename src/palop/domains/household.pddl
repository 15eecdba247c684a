;; palop's household base domain: the paper's 32 object types and 4 properties.
;; Actions take the names the paper's agent uses; preconditions on properties are the
;; closed-world guesses DESIGN.md describes (the agent corrects them from what it senses).
(define (domain household)
  (:requirements :strips :typing :negative-preconditions :conditional-effects)
  (:types item - object
    bed book bottle bowl box cabinet candle cellphone cloth coffeemachine cup desklamp desktop drawer faucet floorlamp fridge houseplant kettle laptop microwave mirror mug pan plate pot showercurtain showerdoor showerhead television toaster toilet - item)
  (:predicates
    (close_to ?o - item)
    (is_open ?o - item)
    (toggled ?o - item)
    (dirty ?o - item)
    (filled ?o - item))

  ;; Reach a pose from which ?o can be seen and touched; the agent is close to one object at a time.
  (:action go_close_to
    :parameters (?o - item)
    :precondition (not (close_to ?o))
    :effect (and (forall (?x - item) (when (close_to ?x) (not (close_to ?x))))
                 (close_to ?o)))

  (:action open
    :parameters (?o - (either book box cabinet drawer fridge laptop microwave showercurtain showerdoor toilet))
    :precondition (and (close_to ?o) (not (is_open ?o)))
    :effect (is_open ?o))

  (:action close
    :parameters (?o - (either book box cabinet drawer fridge laptop microwave showercurtain showerdoor toilet))
    :precondition (and (close_to ?o) (is_open ?o))
    :effect (not (is_open ?o)))

  (:action toggle_on
    :parameters (?o - (either candle cellphone coffeemachine desklamp desktop faucet floorlamp laptop microwave showerhead television toaster))
    :precondition (and (close_to ?o) (not (toggled ?o)))
    :effect (toggled ?o))

  (:action toggle_off
    :parameters (?o - (either candle cellphone coffeemachine desklamp desktop faucet floorlamp laptop microwave showerhead television toaster))
    :precondition (and (close_to ?o) (toggled ?o))
    :effect (not (toggled ?o)))

  (:action dirty
    :parameters (?o - (either bed bowl cloth cup mirror mug pan plate pot))
    :precondition (and (close_to ?o) (not (dirty ?o)))
    :effect (dirty ?o))

  (:action clean
    :parameters (?o - (either bed bowl cloth cup mirror mug pan plate pot))
    :precondition (and (close_to ?o) (dirty ?o))
    :effect (not (dirty ?o)))

  (:action fill
    :parameters (?o - (either bottle bowl cup houseplant kettle mug pot))
    :precondition (and (close_to ?o) (not (filled ?o)))
    :effect (filled ?o))

  (:action empty
    :parameters (?o - (either bottle bowl cup houseplant kettle mug pot))
    :precondition (and (close_to ?o) (filled ?o))
    :effect (not (filled ?o)))
)
