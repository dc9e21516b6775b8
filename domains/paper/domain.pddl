; The paper's domain: agents carry boxes between locations.
; Every action adds the acting agent's state (knowledge + motivation +
; capacity at the location the action refers to) and a base cost to
; total-cost, so the planner gives fewer actions to an agent likely to fail.
(define (domain hrc-boxes)
  (:requirements :strips :typing :durative-actions :numeric-fluents)
  (:types robot human - agent
          agent box - locatable
          location)
  (:predicates
    (at ?x - locatable ?l - location)
    (holding ?a - agent ?b - box)
    (hand-free ?a - agent))
  (:functions
    (knowledge ?a - agent)
    (motivation ?a - agent)
    (capacity ?a - agent ?l - location)
    (base-cost)
    (total-cost))

  (:durative-action move
    :parameters (?a - agent ?from ?to - location)
    :duration (= ?duration 50)
    :condition (at start (at ?a ?from))
    :effect (and (at start (not (at ?a ?from)))
                 (at end (at ?a ?to))
                 (at end (increase (total-cost)
                   (+ (base-cost) (+ (+ (knowledge ?a) (motivation ?a)) (capacity ?a ?to)))))))

  (:durative-action grasp
    :parameters (?a - agent ?b - box ?l - location)
    :duration (= ?duration 10)
    :condition (and (at start (hand-free ?a))
                    (at start (at ?b ?l))
                    (over all (at ?a ?l)))
    :effect (and (at start (not (hand-free ?a)))
                 (at start (not (at ?b ?l)))
                 (at end (holding ?a ?b))
                 (at end (increase (total-cost)
                   (+ (base-cost) (+ (+ (knowledge ?a) (motivation ?a)) (capacity ?a ?l)))))))

  (:durative-action place
    :parameters (?a - agent ?b - box ?l - location)
    :duration (= ?duration 10)
    :condition (and (at start (holding ?a ?b))
                    (over all (at ?a ?l)))
    :effect (and (at start (not (holding ?a ?b)))
                 (at end (at ?b ?l))
                 (at end (hand-free ?a))
                 (at end (increase (total-cost)
                   (+ (base-cost) (+ (+ (knowledge ?a) (motivation ?a)) (capacity ?a ?l))))))))
