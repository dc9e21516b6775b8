; Classical twin of domain.pddl (see domains/paper/classical.pddl): each
; action adds (cost-A ?a ?l), precomputed by the renderer.
(define (domain hrc-assembly-classical)
  (:requirements :strips :typing :action-costs :numeric-fluents)
  (:types robot human - agent
          agent part - locatable
          location)
  (:predicates
    (at ?x - locatable ?l - location)
    (holding ?a - agent ?p - part)
    (hand-free ?a - agent)
    (workbench ?l - location)
    (mounted ?p - part)
    (inspected ?p - part))
  (:functions
    (cost-walk ?a - agent ?l - location) - number
    (cost-pick ?a - agent ?l - location) - number
    (cost-mount ?a - agent ?l - location) - number
    (cost-inspect ?a - agent ?l - location) - number
    (total-cost) - number)

  (:action walk
    :parameters (?a - agent ?from ?to - location)
    :precondition (at ?a ?from)
    :effect (and (not (at ?a ?from))
                 (at ?a ?to)
                 (increase (total-cost) (cost-walk ?a ?to))))

  (:action pick
    :parameters (?a - agent ?p - part ?l - location)
    :precondition (and (hand-free ?a) (at ?p ?l) (at ?a ?l))
    :effect (and (not (hand-free ?a))
                 (not (at ?p ?l))
                 (holding ?a ?p)
                 (increase (total-cost) (cost-pick ?a ?l))))

  (:action mount
    :parameters (?a - agent ?p - part ?l - location)
    :precondition (and (holding ?a ?p) (at ?a ?l) (workbench ?l))
    :effect (and (not (holding ?a ?p))
                 (mounted ?p)
                 (hand-free ?a)
                 (increase (total-cost) (cost-mount ?a ?l))))

  (:action inspect
    :parameters (?a - agent ?p - part ?l - location)
    :precondition (and (mounted ?p) (hand-free ?a) (at ?a ?l) (workbench ?l))
    :effect (and (inspected ?p)
                 (increase (total-cost) (cost-inspect ?a ?l)))))
