(define (problem kitchen)
  (:domain hrc-kitchen)
  (:objects
    chef - human
    carrot onion - item
    board counter pantry stove - place
    arm - robot)
  (:init
    (agent-at arm counter)
    (agent-at chef pantry)
    (apron-on chef)
    (board board)
    (hands-empty arm)
    (hands-empty chef)
    (item-at carrot pantry)
    (item-at onion board)
    (stove stove)
    (= (total-cost) 0)
    (= (base-cost) 1)
    (= (knowledge arm) 0)
    (= (motivation arm) 0)
    (= (capacity arm pantry) 0)
    (= (capacity arm counter) 0)
    (= (capacity arm board) 0)
    (= (capacity arm stove) 0)
    (= (knowledge chef) 1)
    (= (motivation chef) 0)
    (= (capacity chef pantry) 0)
    (= (capacity chef counter) 0)
    (= (capacity chef board) 0)
    (= (capacity chef stove) 0))
  (:goal (and
    (chopped onion)
    (cooked carrot)))
  ; total-time breaks ties between plans of equal cost in favour of parallel ones.
  (:metric minimize (+ (total-cost) (* 0.1 (total-time)))))
