(define (problem paper)
  (:domain hrc-boxes)
  (:objects
    blue green - box
    human - human
    wp1 wp2 wp3 wp4 wp5 - location
    robot - robot)
  (:init
    (at blue wp4)
    (at green wp3)
    (at human wp4)
    (at robot wp1)
    (hand-free human)
    (hand-free robot)
    (= (total-cost) 0)
    (= (base-cost) 1)
    (= (knowledge robot) 0)
    (= (motivation robot) 0)
    (= (capacity robot wp1) 0)
    (= (capacity robot wp2) 0)
    (= (capacity robot wp3) 0)
    (= (capacity robot wp4) 0)
    (= (capacity robot wp5) 0)
    (= (knowledge human) 1)
    (= (motivation human) 0)
    (= (capacity human wp1) 0)
    (= (capacity human wp2) 0)
    (= (capacity human wp3) 0)
    (= (capacity human wp4) 0)
    (= (capacity human wp5) 0))
  (:goal (and
    (at green wp2)
    (at blue wp5)))
  ; total-time breaks ties between plans of equal cost in favour of parallel ones.
  (:metric minimize (+ (total-cost) (* 0.125 (total-time)))))
