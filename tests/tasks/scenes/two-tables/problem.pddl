(define (problem across-the-room)
  (:domain kitchen)
  (:objects
    franka - robot
    nowhere - place
    table_a table_b - surface
    spam_box - item)
  (:init
    (robot-at franka nowhere)
    (hand-empty franka)
    (in spam_box table_a) (full table_a))
  (:goal (in spam_box table_b)))
