; The paper's domain with interaction actions (the paper's future work): the
; robot can encourage a human (restoring motivation) or explain the task
; (restoring knowledge) instead of taking the human's work over. Each takes
; time and costs the robot's state plus a constant, so the planner weighs
; interacting against reallocating. The effect is a numeric assign on the
; human's state function, which the simulator applies from this file.
; The original header:
; The paper's domain: agents carry boxes between locations.
; Every action adds the acting agent's state (knowledge + motivation +
; capacity at the location the action refers to) and a base cost to
; total-cost, so the planner gives fewer actions to an agent likely to fail.
(define (domain hrc-boxes-interact)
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
    :condition (and (at start (at ?a ?from)) (at start (< (motivation ?a) 5)) (at start (< (knowledge ?a) 5)))
    :effect (and (at start (not (at ?a ?from)))
                 (at end (at ?a ?to))
                 (at end (increase (total-cost)
                   (+ (base-cost) (+ (+ (knowledge ?a) (motivation ?a)) (capacity ?a ?to)))))))

  (:durative-action grasp
    :parameters (?a - agent ?b - box ?l - location)
    :duration (= ?duration 10)
    :condition (and (at start (< (motivation ?a) 5)) (at start (< (knowledge ?a) 5)) (at start (hand-free ?a))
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
    :condition (and (at start (< (motivation ?a) 5)) (at start (< (knowledge ?a) 5)) (at start (holding ?a ?b))
                    (over all (at ?a ?l)))
    :effect (and (at start (not (holding ?a ?b)))
                 (at end (at ?b ?l))
                 (at end (hand-free ?a))
                 (at end (increase (total-cost)
                   (+ (base-cost) (+ (+ (knowledge ?a) (motivation ?a)) (capacity ?a ?l)))))))

  ; The robot, its hands free (so it does one thing at a time), talks to the
  ; human where the human is; the human's motivation (knowledge) is 0
  ; afterwards. The constant is the cost of interrupting the
  ; person: 1 for a word of encouragement, 2 for an explanation.
  (:durative-action encourage
    :parameters (?r - robot ?h - human ?l - location)
    :duration (= ?duration 10)
    :condition (and (at start (hand-free ?r)) (over all (at ?h ?l)))
    :effect (and (at start (not (hand-free ?r)))
                 (at end (hand-free ?r))
                 (at end (assign (motivation ?h) 0))
                 (at end (increase (total-cost)
                   (+ (+ (base-cost) 1) (+ (+ (knowledge ?r) (motivation ?r)) (capacity ?r ?l)))))))

  (:durative-action explain
    :parameters (?r - robot ?h - human ?l - location)
    :duration (= ?duration 20)
    :condition (and (at start (hand-free ?r)) (over all (at ?h ?l)))
    :effect (and (at start (not (hand-free ?r)))
                 (at end (hand-free ?r))
                 (at end (assign (knowledge ?h) 0))
                 (at end (increase (total-cost)
                   (+ (+ (base-cost) 2) (+ (+ (knowledge ?r) (motivation ?r)) (capacity ?r ?l))))))))
