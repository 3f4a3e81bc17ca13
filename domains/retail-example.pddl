; One shelf with two rows; item3 (a cereal box) sits in the drinks row.
(define (problem retail-example)
  (:domain retail)
  (:objects
    robot1 - robot
    start - waypoint
    backroom - buffer
    shelf1-row1 shelf1-row2 - shelf-row
    drinks cereals - product-group
    item1 item2 item3 item4 - item)
  (:init
    (robot-at robot1 start)
    (hand-empty robot1)
    (item-at item1 shelf1-row1) (item-at item2 shelf1-row1) (item-at item3 shelf1-row1)
    (item-at item4 shelf1-row2)
    (belongs item1 drinks) (belongs item2 drinks) (belongs item3 cereals)
    (belongs item4 cereals)
    (group-row drinks shelf1-row1) (group-row cereals shelf1-row2)
    (= (distance start backroom) 8) (= (distance backroom start) 8)
    (= (distance start shelf1-row1) 4) (= (distance shelf1-row1 start) 4)
    (= (distance start shelf1-row2) 4) (= (distance shelf1-row2 start) 4)
    (= (distance backroom shelf1-row1) 6) (= (distance shelf1-row1 backroom) 6)
    (= (distance backroom shelf1-row2) 6) (= (distance shelf1-row2 backroom) 6)
    (= (distance shelf1-row1 shelf1-row2) 1) (= (distance shelf1-row2 shelf1-row1) 1)
    (= (total-cost) 0))
  (:goal (and (item-at item3 shelf1-row2)))
  (:metric minimize (total-cost)))
