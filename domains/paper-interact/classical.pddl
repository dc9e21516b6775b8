; Classical twin of domain.pddl, written by hand: a classical twin cannot carry
; the numeric effects of encourage and explain, so here they only cost and
; change nothing, and a classical planner (Fast Downward) never chooses them:
; only the temporal planners plan interactions.
; Classical twin of domain.pddl for planners without durative actions or
; arithmetic cost expressions (Fast Downward). The renderer precomputes, for
; each action A, (cost-A ?a ?l) = 100 * (base-cost + knowledge + motivation +
; capacity at ?l + time_weight * the duration of A), rounded to a whole number
; as Fast Downward requires: the durative metric's total-time term becomes the
; sum of durations, which a sequential plan has.
(define (domain hrc-boxes-interact-classical)
  (:requirements :strips :typing :action-costs :numeric-fluents)
  (:types robot human - agent
          agent box - locatable
          location)
  (:predicates
    (at ?x - locatable ?l - location)
    (holding ?a - agent ?b - box)
    (hand-free ?a - agent))
  (:functions
    (cost-move ?a - agent ?l - location) - number
    (cost-grasp ?a - agent ?l - location) - number
    (cost-place ?a - agent ?l - location) - number
    (cost-encourage ?a - agent ?l - location) - number
    (cost-explain ?a - agent ?l - location) - number
    (total-cost) - number)

  (:action move
    :parameters (?a - agent ?from ?to - location)
    :precondition (at ?a ?from)
    :effect (and (not (at ?a ?from))
                 (at ?a ?to)
                 (increase (total-cost) (cost-move ?a ?to))))

  (:action grasp
    :parameters (?a - agent ?b - box ?l - location)
    :precondition (and (hand-free ?a) (at ?b ?l) (at ?a ?l))
    :effect (and (not (hand-free ?a))
                 (not (at ?b ?l))
                 (holding ?a ?b)
                 (increase (total-cost) (cost-grasp ?a ?l))))

  (:action place
    :parameters (?a - agent ?b - box ?l - location)
    :precondition (and (holding ?a ?b) (at ?a ?l))
    :effect (and (not (holding ?a ?b))
                 (at ?b ?l)
                 (hand-free ?a)
                 (increase (total-cost) (cost-place ?a ?l))))

  (:action encourage
    :parameters (?r - robot ?h - human ?l - location)
    :precondition (and (hand-free ?r) (at ?h ?l))
    :effect (and (increase (total-cost) (cost-encourage ?r ?l))))

  (:action explain
    :parameters (?r - robot ?h - human ?l - location)
    :precondition (and (hand-free ?r) (at ?h ?l))
    :effect (and (increase (total-cost) (cost-explain ?r ?l)))))
