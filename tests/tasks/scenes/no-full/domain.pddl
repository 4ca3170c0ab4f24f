; The kitchen domain without the `full` predicate (any number of items per holder) and without
; `hand-empty` (the hand is empty when it holds nothing: a negative precondition on holding).
(define (domain kitchen-no-full)
  (:requirements :strips :typing :negative-preconditions :equality)
  (:types
    robot place item - object
    item_holder handle - place
    surface drawer - item_holder)
  (:predicates
    (robot-at ?r - robot ?p - place)
    (holding ?r - robot ?i - item)
    (in ?i - item ?h - item_holder)
    (closed ?h - item_holder)
    (handle-of ?m - handle ?d - drawer))
  (:action navigate
    :parameters (?r - robot ?from - place ?to - place)
    :precondition (and (robot-at ?r ?from) (not (= ?from ?to)))
    :effect (and (not (robot-at ?r ?from)) (robot-at ?r ?to)))
  (:action open-drawer
    :parameters (?r - robot ?d - drawer ?m - handle ?i - item)
    :precondition (and (robot-at ?r ?m) (not (holding ?r ?i)) (handle-of ?m ?d) (closed ?d))
    :effect (not (closed ?d)))
  (:action close-drawer
    :parameters (?r - robot ?d - drawer ?m - handle)
    :precondition (and (robot-at ?r ?m) (handle-of ?m ?d) (not (closed ?d)))
    :effect (closed ?d))
  (:action pick-up
    :parameters (?r - robot ?i - item ?h - item_holder)
    :precondition (and (robot-at ?r ?h) (in ?i ?h) (not (closed ?h)))
    :effect (and (holding ?r ?i) (not (in ?i ?h))))
  (:action place
    :parameters (?r - robot ?i - item ?h - item_holder)
    :precondition (and (robot-at ?r ?h) (holding ?r ?i) (not (closed ?h)))
    :effect (and (not (holding ?r ?i)) (in ?i ?h))))
