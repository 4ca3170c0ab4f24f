(define (problem lying-sugar-to-the-countertop)
  (:domain kitchen)
  (:objects
    franka - robot
    nowhere - place
    burner countertop left_counter - surface
    indigo_drawer - drawer
    indigo_drawer_handle - handle
    sugar_box spam_box - item)
  (:init
    (robot-at franka nowhere)
    (hand-empty franka)
    (in sugar_box left_counter) (full left_counter)
    (in spam_box countertop) (full countertop)
    (closed indigo_drawer)
    (handle-of indigo_drawer_handle indigo_drawer))
  (:goal (and
    (in sugar_box countertop)
    (in spam_box indigo_drawer)
    (closed indigo_drawer))))
