(define (problem spam-into-the-second-drawer)
  (:domain kitchen)
  (:objects
    franka - robot
    nowhere - place
    burner countertop - surface
    indigo_drawer hitman_drawer - drawer
    indigo_drawer_handle hitman_drawer_handle - handle
    sugar_box spam_box - item)
  (:init
    (robot-at franka nowhere)
    (hand-empty franka)
    (in sugar_box burner) (full burner)
    (in spam_box countertop) (full countertop)
    (closed indigo_drawer) (closed hitman_drawer)
    (handle-of indigo_drawer_handle indigo_drawer)
    (handle-of hitman_drawer_handle hitman_drawer))
  (:goal (and
    (in sugar_box countertop)
    (in spam_box hitman_drawer)
    (closed indigo_drawer)
    (closed hitman_drawer))))
