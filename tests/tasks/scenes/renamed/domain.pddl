; The kitchen domain with other action names (move, grasp, release, pull-open, push-shut): the executor
; binds each to its skill by its effects, with no mapping in the scene.
(define (domain kitchen-renamed)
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
  (:action move
    :parameters (?r - robot ?from - place ?to - place)
    :precondition (and (robot-at ?r ?from) (not (= ?from ?to)))
    :effect (and (not (robot-at ?r ?from)) (robot-at ?r ?to)))
  (:action pull-open
    :parameters (?r - robot ?d - drawer ?m - handle)
    :precondition (and (robot-at ?r ?m) (hand-empty ?r) (handle-of ?m ?d) (closed ?d))
    :effect (not (closed ?d)))
  (:action push-shut
    :parameters (?r - robot ?d - drawer ?m - handle)
    :precondition (and (robot-at ?r ?m) (hand-empty ?r) (handle-of ?m ?d) (not (closed ?d)))
    :effect (closed ?d))
  (:action grasp
    :parameters (?r - robot ?i - item ?h - item_holder)
    :precondition (and (robot-at ?r ?h) (hand-empty ?r) (in ?i ?h) (not (closed ?h)))
    :effect (and (not (hand-empty ?r)) (holding ?r ?i) (not (in ?i ?h)) (not (full ?h))))
  (:action release
    :parameters (?r - robot ?i - item ?h - item_holder)
    :precondition (and (robot-at ?r ?h) (holding ?r ?i) (not (closed ?h)) (not (full ?h)))
    :effect (and (hand-empty ?r) (not (holding ?r ?i)) (in ?i ?h) (full ?h))))
