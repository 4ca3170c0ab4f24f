; The kitchen domain without the `full` predicate: a holder takes any number of items.
(define (domain kitchen-no-full)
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
    (closed ?h - item_holder)
    (handle-of ?m - handle ?d - drawer))

  (:action navigate
    :parameters (?r - robot ?from - place ?to - place)
    :precondition (and (robot-at ?r ?from) (not (robot-at ?r ?to)) (not (= ?from ?to)))
    :effect (and (not (robot-at ?r ?from)) (robot-at ?r ?to)))

  (:action open-drawer
    :parameters (?r - robot ?d - drawer ?m - handle)
    :precondition (and (robot-at ?r ?m) (hand-empty ?r) (handle-of ?m ?d) (closed ?d))
    :effect (not (closed ?d)))

  (:action close-drawer
    :parameters (?r - robot ?d - drawer ?m - handle)
    :precondition (and (robot-at ?r ?m) (hand-empty ?r) (handle-of ?m ?d) (not (closed ?d)))
    :effect (closed ?d))

  (:action pick-up
    :parameters (?r - robot ?i - item ?h - item_holder)
    :precondition (and (robot-at ?r ?h) (hand-empty ?r) (in ?i ?h) (not (closed ?h)))
    :effect (and (not (hand-empty ?r)) (holding ?r ?i) (not (in ?i ?h)) ))

  (:action place
    :parameters (?r - robot ?i - item ?h - item_holder)
    :precondition (and (robot-at ?r ?h) (holding ?r ?i) (not (closed ?h)))
    :effect (and (hand-empty ?r) (not (holding ?r ?i)) (in ?i ?h))))
