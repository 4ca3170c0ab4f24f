; The seed's task with the drawer starting open (no (closed indigo_drawer) in the initial state).
(define (problem move-boxes-drawer-open)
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
    (handle-of indigo_drawer_handle indigo_drawer))
  (:goal (and
    (in sugar_box countertop)
    (in spam_box indigo_drawer)
    (closed indigo_drawer))))
