; The kitchen domain with every action's robot parameter last and the place parameters first: roles come
; from the effects, not from argument positions.
(define (domain kitchen-robot-last)
  (:requirements :strips :typing :negative-preconditions :equality)
  (:types
    robot place item - object
    item_holder handle - place
    surface drawer - item_holder)
  (:predicates
    (robot-at ?r - robot ?p - place)
    (hand-empty ?r - robot)
    (holding ?r - robot ?i - item)
    (in ?i - item ?h - item_holder)
    (full ?h - item_holder)
    (closed ?h - item_holder)
    (handle-of ?m - handle ?d - drawer))
  (:action navigate
    :parameters (?to - place ?from - place ?r - robot)
    :precondition (and (robot-at ?r ?from) (not (= ?from ?to)))
    :effect (and (not (robot-at ?r ?from)) (robot-at ?r ?to)))
  (:action open-drawer
    :parameters (?m - handle ?d - drawer ?r - robot)
    :precondition (and (robot-at ?r ?m) (hand-empty ?r) (handle-of ?m ?d) (closed ?d))
    :effect (not (closed ?d)))
  (:action close-drawer
    :parameters (?m - handle ?d - drawer ?r - robot)
    :precondition (and (robot-at ?r ?m) (hand-empty ?r) (handle-of ?m ?d) (not (closed ?d)))
    :effect (closed ?d))
  (:action pick-up
    :parameters (?h - item_holder ?i - item ?r - robot)
    :precondition (and (robot-at ?r ?h) (hand-empty ?r) (in ?i ?h) (not (closed ?h)))
    :effect (and (not (hand-empty ?r)) (holding ?r ?i) (not (in ?i ?h)) (not (full ?h))))
  (:action place
    :parameters (?h - item_holder ?i - item ?r - robot)
    :precondition (and (robot-at ?r ?h) (holding ?r ?i) (not (closed ?h)) (not (full ?h)))
    :effect (and (hand-empty ?r) (not (holding ?r ?i)) (in ?i ?h) (full ?h))))
