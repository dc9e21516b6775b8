(define (problem assembly)
  (:domain hrc-assembly)
  (:objects
    human - human
    bench dock store - location
    cover gear shaft - part
    robot - robot)
  (:init
    (at cover bench)
    (at gear store)
    (at human bench)
    (at robot dock)
    (at shaft store)
    (hand-free human)
    (hand-free robot)
    (workbench bench)
    (= (total-cost) 0)
    (= (base-cost) 1)
    (= (knowledge robot) 0)
    (= (motivation robot) 0)
    (= (capacity robot store) 0)
    (= (capacity robot bench) 0)
    (= (capacity robot dock) 0)
    (= (knowledge human) 1)
    (= (motivation human) 0)
    (= (capacity human store) 0)
    (= (capacity human bench) 0)
    (= (capacity human dock) 0))
  (:goal (and
    (mounted gear)
    (mounted shaft)
    (mounted cover)
    (inspected gear)))
  ; total-time breaks ties between plans of equal cost in favour of parallel ones.
  (:metric minimize (+ (total-cost) (* 0.1 (total-time)))))
