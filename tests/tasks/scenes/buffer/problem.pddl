; The boxes' goals swapped: the spam box onto the burner, the sugar box onto the countertop. Each goal place
; is occupied by the other box, so one of them must wait somewhere: only the spam box fits the drawer.
(define (problem swapped-goals)
  (:domain kitchen)
  (:objects
    franka - robot
    nowhere - place
    burner countertop - surface
    indigo_drawer - drawer
    indigo_drawer_handle - handle
    sugar_box spam_box - item)
  (:init
    (robot-at franka nowhere)
    (hand-empty franka)
    (in sugar_box burner) (full burner)
    (in spam_box countertop) (full countertop)
    (closed indigo_drawer)
    (handle-of indigo_drawer_handle indigo_drawer))
  (:goal (and
    (in sugar_box countertop)
    (in spam_box burner))))
