; shelfbot retail domain: a mobile manipulator corrects misplaced products.
;
; Navigation is a `move` (a goto) between the points that matter: shelf rows, the buffer
; (backroom) and the robot's start point, with the travel distance as the action cost
; (`(distance ?from ?to)` must be given for every pair the robot may travel). Without a
; `:metric` every action costs 1 and no distances are needed.
;
; The robot has one gripper: `(hand-empty ?r)` holds while it carries nothing, so at most one
; item is in the gripper.
(define (domain retail)
  (:requirements :strips :typing :negative-preconditions :equality :action-costs)
  (:types
    robot location product-group item - object
    shelf-row buffer waypoint - location)
  (:predicates
    (robot-at ?r - robot ?l - location)
    (item-at ?i - item ?l - location)
    (holding ?r - robot ?i - item)
    (hand-empty ?r - robot)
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

  ; grasp an item at the robot's location with the empty gripper
  (:action pick-up
    :parameters (?r - robot ?i - item ?l - location)
    :precondition (and (robot-at ?r ?l) (item-at ?i ?l) (hand-empty ?r))
    :effect (and (holding ?r ?i) (not (item-at ?i ?l)) (not (hand-empty ?r))
                 (increase (total-cost) 1)))

  ; place the held item at the robot's location
  (:action put-down
    :parameters (?r - robot ?i - item ?l - location)
    :precondition (and (robot-at ?r ?l) (holding ?r ?i))
    :effect (and (item-at ?i ?l) (hand-empty ?r) (not (holding ?r ?i))
                 (increase (total-cost) 1))))
