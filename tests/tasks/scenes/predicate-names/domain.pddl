; The kitchen domain in other words: at, free, carrying, on, occupied, shut. The scene says which is which.
(define (domain kitchen-words)
  (:requirements :strips :typing :negative-preconditions :equality)
  (:types
    robot place item - object
    item_holder handle - place
    surface drawer - item_holder)
  (:predicates
    (at ?r - robot ?p - place)
    (free ?r - robot)
    (carrying ?r - robot ?i - item)
    (on ?i - item ?h - item_holder)
    (occupied ?h - item_holder)
    (shut ?h - item_holder)
    (handle-of ?m - handle ?d - drawer))

  (:action navigate
    :parameters (?r - robot ?from - place ?to - place)
    :precondition (and (at ?r ?from) (not (at ?r ?to)) (not (= ?from ?to)))
    :effect (and (not (at ?r ?from)) (at ?r ?to)))

  (:action open-drawer
    :parameters (?r - robot ?d - drawer ?m - handle)
    :precondition (and (at ?r ?m) (free ?r) (handle-of ?m ?d) (shut ?d))
    :effect (not (shut ?d)))

  (:action close-drawer
    :parameters (?r - robot ?d - drawer ?m - handle)
    :precondition (and (at ?r ?m) (free ?r) (handle-of ?m ?d) (not (shut ?d)))
    :effect (shut ?d))

  (:action pick-up
    :parameters (?r - robot ?i - item ?h - item_holder)
    :precondition (and (at ?r ?h) (free ?r) (on ?i ?h) (not (shut ?h)))
    :effect (and (not (free ?r)) (carrying ?r ?i) (not (on ?i ?h)) (not (occupied ?h))))

  (:action place
    :parameters (?r - robot ?i - item ?h - item_holder)
    :precondition (and (at ?r ?h) (carrying ?r ?i) (not (shut ?h)) (not (occupied ?h)))
    :effect (and (free ?r) (not (carrying ?r ?i)) (on ?i ?h) (occupied ?h))))
