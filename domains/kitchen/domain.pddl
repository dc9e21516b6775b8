; A kitchen: agents walk between places, take and put items, chop them on a
; board and cook them on a stove. Its names are its own (agent-at, item-at,
; carries, hands-empty, the type place): hrcplan reads them from domain.yaml
; beside this file. It has no classical twin and no problem template of its
; own: hrcplan generates the twin and uses its default template.
; Chopping and cooking cost 1 more than the other actions.
(define (domain hrc-kitchen)
  (:requirements :strips :typing :durative-actions :numeric-fluents)
  (:types robot human - agent
          item place)
  (:predicates
    (agent-at ?a - agent ?p - place)
    (item-at ?i - item ?p - place)
    (carries ?a - agent ?i - item)
    (hands-empty ?a - agent)
    (apron-on ?a - agent)
    (board ?p - place)
    (stove ?p - place)
    (chopped ?i - item)
    (cooked ?i - item))
  (:functions
    (knowledge ?a - agent)
    (motivation ?a - agent)
    (capacity ?a - agent ?p - place)
    (base-cost)
    (total-cost))

  (:durative-action walk
    :parameters (?a - agent ?from ?to - place)
    :duration (= ?duration 40)
    :condition (at start (agent-at ?a ?from))
    :effect (and (at start (not (agent-at ?a ?from)))
                 (at end (agent-at ?a ?to))
                 (at end (increase (total-cost)
                   (+ (base-cost) (+ (+ (knowledge ?a) (motivation ?a)) (capacity ?a ?to)))))))

  (:durative-action take
    :parameters (?a - agent ?i - item ?p - place)
    :duration (= ?duration 8)
    :condition (and (at start (hands-empty ?a))
                    (at start (item-at ?i ?p))
                    (over all (agent-at ?a ?p)))
    :effect (and (at start (not (hands-empty ?a)))
                 (at start (not (item-at ?i ?p)))
                 (at end (carries ?a ?i))
                 (at end (increase (total-cost)
                   (+ (base-cost) (+ (+ (knowledge ?a) (motivation ?a)) (capacity ?a ?p)))))))

  (:durative-action put
    :parameters (?a - agent ?i - item ?p - place)
    :duration (= ?duration 8)
    :condition (and (at start (carries ?a ?i))
                    (over all (agent-at ?a ?p)))
    :effect (and (at start (not (carries ?a ?i)))
                 (at end (item-at ?i ?p))
                 (at end (hands-empty ?a))
                 (at end (increase (total-cost)
                   (+ (base-cost) (+ (+ (knowledge ?a) (motivation ?a)) (capacity ?a ?p)))))))

  (:durative-action chop
    :parameters (?a - agent ?i - item ?p - place)
    :duration (= ?duration 30)
    :condition (and (at start (hands-empty ?a))
                    (over all (item-at ?i ?p))
                    (over all (board ?p))
                    (over all (agent-at ?a ?p)))
    :effect (and (at start (not (hands-empty ?a)))
                 (at end (hands-empty ?a))
                 (at end (chopped ?i))
                 (at end (increase (total-cost)
                   (+ 1 (+ (base-cost) (+ (+ (knowledge ?a) (motivation ?a)) (capacity ?a ?p))))))))

  (:durative-action cook
    :parameters (?a - agent ?i - item ?p - place)
    :duration (= ?duration 40)
    :condition (and (at start (hands-empty ?a))
                    (at start (chopped ?i))
                    (over all (item-at ?i ?p))
                    (over all (stove ?p))
                    (over all (agent-at ?a ?p)))
    :effect (and (at start (not (hands-empty ?a)))
                 (at end (hands-empty ?a))
                 (at end (cooked ?i))
                 (at end (increase (total-cost)
                   (+ 1 (+ (base-cost) (+ (+ (knowledge ?a) (motivation ?a)) (capacity ?a ?p)))))))))
