; An assembly task: agents walk between the store and the workbench, pick
; parts, mount them on the product at the workbench and inspect mounted
; parts. Each action adds the acting agent's state (knowledge + motivation
; + capacity at the action's location) and a base cost to total-cost, as in
; the paper's domain; the actions, durations and locations differ.
; Inspecting takes both hands, so an agent does one thing at a time.
(define (domain hrc-assembly)
  (:requirements :strips :typing :durative-actions :numeric-fluents)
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
    (knowledge ?a - agent)
    (motivation ?a - agent)
    (capacity ?a - agent ?l - location)
    (base-cost)
    (total-cost))

  (:durative-action walk
    :parameters (?a - agent ?from ?to - location)
    :duration (= ?duration 30)
    :condition (at start (at ?a ?from))
    :effect (and (at start (not (at ?a ?from)))
                 (at end (at ?a ?to))
                 (at end (increase (total-cost)
                   (+ (base-cost) (+ (+ (knowledge ?a) (motivation ?a)) (capacity ?a ?to)))))))

  (:durative-action pick
    :parameters (?a - agent ?p - part ?l - location)
    :duration (= ?duration 5)
    :condition (and (at start (hand-free ?a))
                    (at start (at ?p ?l))
                    (over all (at ?a ?l)))
    :effect (and (at start (not (hand-free ?a)))
                 (at start (not (at ?p ?l)))
                 (at end (holding ?a ?p))
                 (at end (increase (total-cost)
                   (+ (base-cost) (+ (+ (knowledge ?a) (motivation ?a)) (capacity ?a ?l)))))))

  (:durative-action mount
    :parameters (?a - agent ?p - part ?l - location)
    :duration (= ?duration 20)
    :condition (and (at start (holding ?a ?p))
                    (over all (at ?a ?l))
                    (over all (workbench ?l)))
    :effect (and (at start (not (holding ?a ?p)))
                 (at end (mounted ?p))
                 (at end (hand-free ?a))
                 (at end (increase (total-cost)
                   (+ (base-cost) (+ (+ (knowledge ?a) (motivation ?a)) (capacity ?a ?l)))))))

  (:durative-action inspect
    :parameters (?a - agent ?p - part ?l - location)
    :duration (= ?duration 15)
    :condition (and (at start (mounted ?p))
                    (at start (hand-free ?a))
                    (over all (at ?a ?l))
                    (over all (workbench ?l)))
    :effect (and (at start (not (hand-free ?a)))
                 (at end (hand-free ?a))
                 (at end (inspected ?p))
                 (at end (increase (total-cost)
                   (+ (base-cost) (+ (+ (knowledge ?a) (motivation ?a)) (capacity ?a ?l))))))))
