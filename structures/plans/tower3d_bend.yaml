# A 3-D shape change of structures/tower3d.yaml: the tower bends, its top triangle's
# centroid moving 0.36 m in +x in 24 steps of 15 mm while its y stays put (Eq. 3.17 as
# expressions). Collision detection is on (Section 3.2): from step 21 on a tendon of the
# second stage touches a bar of the third, and the clearance constraint holds the shape.
#   tenscli plan structures/tower3d.yaml structures/plans/tower3d_bend.yaml -o plan.h5
steps: 24
shape_constraints:
  # the initial centroid of nodes 16-18 is on the z axis (to 1e-10 m)
  - (x16 + x17 + x18) / 3 = 0.36 * s
  - (y16 + y17 + y18) / 3 = 0
objective: {control_effort: 1.0}
constraints:
  min_tendon_length: 0.05
  max_force_change: {fraction_of_max_tendon_force: 0.10}
  collision: true
