(define (problem move-boxes-no-full)
  (:domain kitchen-no-full)
  (:objects
    franka - robot
    nowhere - place
    burner countertop - surface
    indigo_drawer - drawer
    indigo_drawer_handle - handle
    sugar_box spam_box - item)
  (:init
    (robot-at franka nowhere)
    (in sugar_box burner)
    (in spam_box countertop)
    (closed indigo_drawer)
    (handle-of indigo_drawer_handle indigo_drawer))
  (:goal (and
    (in sugar_box countertop)
    (in spam_box indigo_drawer)
    (closed indigo_drawer))))
