; shelfbot store domain: a mobile manipulator keeps a store's shelves in order.
;
; One domain covers the anomaly types of anomalies.yaml (its goal templates write the goal):
;   misplaced      (item-at ?i ?row-of-its-group) or (item-at ?i ?buffer)
;   out-of-stock   (item-at ?stock ?vacant-row) for stock items from the backroom buffer
;   misalignment   (aligned ?i): `realign` stands a fallen item up where it is
;   rearrangement  (item-at ?i ?row-of-its-group) for every item of a shuffled row
;   gap            (item-at ?stock ?row) for stock items, one per empty slot of the gap
;
; Navigation is a `move` (a goto) between the points that matter: shelf rows, the buffer
; (backroom) and the robot's start point, with the travel distance as the action cost
; (`(distance ?from ?to)` must be given for every pair the robot may travel).
;
; Costs are in one unit, centimetres of driving (0.02 s of robot time at 0.5 m/s): an arm
; action costs what its time would cost in driving (pick-up and put-down about 6 s = 300,
; realign about 9 s = 450). With arm actions priced like that, an optimal plan never juggles
; items it does not have to, and A* does not search through such juggling either.
;
; Capacity: `(free ?l ?n)` says location ?l has ?n free slots (counts are objects n0, n1, ...
; chained by `(succ ?n ?n+1)`), so a plan never puts more items in a row than it holds: a
; shuffled pair of full rows is sorted through the buffer.
;
; The robot has one gripper: `(hand-empty ?r)` holds while it carries nothing.
(define (domain store)
  (:requirements :strips :typing :negative-preconditions :equality :action-costs)
  (:types
    robot location product-group item count - object
    shelf-row buffer waypoint - location)
  (:predicates
    (robot-at ?r - robot ?l - location)
    (item-at ?i - item ?l - location)
    (holding ?r - robot ?i - item)
    (hand-empty ?r - robot)
    (aligned ?i - item)
    (free ?l - location ?n - count)
    (succ ?n ?m - count)
    (belongs ?i - item ?g - product-group)
    (group-row ?g - product-group ?l - shelf-row))
  (:functions
    (total-cost) - number
    (distance ?from ?to - location) - number)

  ; drive the base from one point of interest to another
  (:action move
    :parameters (?r - robot ?from ?to - location)
    :precondition (and (robot-at ?r ?from) (not (= ?from ?to)))
    :effect (and (not (robot-at ?r ?from)) (robot-at ?r ?to)
                 (increase (total-cost) (distance ?from ?to))))

  ; grasp an item at the robot's location with the empty gripper: its slot becomes free
  (:action pick-up
    :parameters (?r - robot ?i - item ?l - location ?n ?m - count)
    :precondition (and (robot-at ?r ?l) (item-at ?i ?l) (hand-empty ?r)
                       (free ?l ?n) (succ ?n ?m))
    :effect (and (holding ?r ?i) (not (item-at ?i ?l)) (not (hand-empty ?r))
                 (not (free ?l ?n)) (free ?l ?m)
                 (increase (total-cost) 300)))

  ; place the held item in a free slot at the robot's location, standing upright
  (:action put-down
    :parameters (?r - robot ?i - item ?l - location ?n ?m - count)
    :precondition (and (robot-at ?r ?l) (holding ?r ?i) (free ?l ?n) (succ ?m ?n))
    :effect (and (item-at ?i ?l) (hand-empty ?r) (not (holding ?r ?i)) (aligned ?i)
                 (not (free ?l ?n)) (free ?l ?m)
                 (increase (total-cost) 300)))

  ; stand a fallen (misaligned) item up in its slot: grasp, turn the wrist, place, release
  (:action realign
    :parameters (?r - robot ?i - item ?l - shelf-row)
    :precondition (and (robot-at ?r ?l) (item-at ?i ?l) (hand-empty ?r) (not (aligned ?i)))
    :effect (and (aligned ?i) (increase (total-cost) 450))))
