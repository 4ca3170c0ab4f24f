; The problem's :init is wrong about where the boxes are (they are swapped, and the drawer is said to be
; open): the executor reads the start off the simulation, reports each difference and plans from what it sees.
(define (problem move-boxes-wrong-init)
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
    (in sugar_box countertop) (full countertop)
    (in spam_box burner) (full burner)
    (handle-of indigo_drawer_handle indigo_drawer))
  (:goal (and
    (in sugar_box countertop)
    (in spam_box indigo_drawer)
    (closed indigo_drawer))))
