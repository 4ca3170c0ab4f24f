; Each box's goal place is occupied by the other box: one of them must wait somewhere. The PDDL allows the
; drawer for either; the geometry rules out the sugar box (17.5 cm tall in an 8.5 cm drawer).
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
    (in spam_box burner) (full burner)
    (in sugar_box countertop) (full countertop)
    (closed indigo_drawer)
    (handle-of indigo_drawer_handle indigo_drawer))
  (:goal (and
    (in sugar_box burner)
    (in spam_box countertop))))
