; The seed's task: the sugar box from the burner to the countertop, the spam box from the countertop into the
; drawer, and the drawer closed at the end. The robot starts "nowhere" (its start pose).
(define (problem move-boxes)
  (:domain kitchen-tidy)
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
    (in spam_box indigo_drawer)
    (closed indigo_drawer))))
