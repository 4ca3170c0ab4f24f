; The boxes swapped: the spam box starts on the burner, the sugar box on the countertop.
(define (problem swapped-boxes)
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
    (in spam_box indigo_drawer)
    (closed indigo_drawer))))
