; The seed's task: the sugar box from the burner to the countertop, the spam box from the countertop into the
; drawer, and the drawer closed at the end. The robot starts "nowhere" (its start pose).
(define (problem move-boxes)
  (:domain kitchen-words)
  (:objects
    franka - robot
    nowhere - place
    burner countertop - surface
    indigo_drawer - drawer
    indigo_drawer_handle - handle
    sugar_box spam_box - item)
  (:init
    (at franka nowhere)
    (free franka)
    (on sugar_box burner) (occupied burner)
    (on spam_box countertop) (occupied countertop)
    (shut indigo_drawer)
    (handle-of indigo_drawer_handle indigo_drawer))
  (:goal (and
    (on sugar_box countertop)
    (on spam_box indigo_drawer)
    (shut indigo_drawer))))
