; The kitchen domain with an action no skill carries out: refused when the task loads.
; The kitchen task as a planning domain, written for kitchen-sim from the seed report's description: a robot
; that is near one place at a time and holds at most one item; items rest in item holders (surfaces and
; drawers), one item per holder; a drawer is opened and closed through its handle, and nothing can be taken
; from or put into a closed holder. The actions are the report's: navigate, open-drawer, close-drawer,
; pick-up, place.
(define (domain kitchen-tidy)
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
    :effect (and (not (hand-empty ?r)) (holding ?r ?i) (not (in ?i ?h)) (not (full ?h))))

  (:action place
    :parameters (?r - robot ?i - item ?h - item_holder)
    :precondition (and (robot-at ?r ?h) (holding ?r ?i) (not (closed ?h)) (not (full ?h)))
    :effect (and (hand-empty ?r) (not (holding ?r ?i)) (in ?i ?h) (full ?h)))
  ; No skill does this: it only forgets that a holder is full.
  (:action tidy
    :parameters (?r - robot ?h - item_holder)
    :precondition (and (robot-at ?r ?h) (full ?h))
    :effect (not (full ?h))))
