(define (problem paper)
  (:domain hrc-boxes-classical)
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
    (= (action-cost robot wp1) 10)
    (= (action-cost robot wp2) 10)
    (= (action-cost robot wp3) 10)
    (= (action-cost robot wp4) 10)
    (= (action-cost robot wp5) 10)
    (= (action-cost human wp1) 11)
    (= (action-cost human wp2) 11)
    (= (action-cost human wp3) 11)
    (= (action-cost human wp4) 11)
    (= (action-cost human wp5) 11))
  (:goal (and
    (at green wp2)
    (at blue wp5)))
  (:metric minimize (total-cost)))
