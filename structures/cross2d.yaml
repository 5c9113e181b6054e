# A single 2-D cross: the structure of Section 5.2.1 (model checks against a
# multibody package), here with the geometry and steel of the thesis example's
# first cross (Appendix A): two crossing bars in a 0.5 m x 0.25 m rectangle of tendons.
name: cross2d
description: >-
  Single 2-D cross (Section 5.2.1): bars 1-4 and 2-3 inside the tendon rectangle
  1-2-4-3. Supported like the thesis example: node 2 in x and y, node 1 in x.
dimension: 2
nodes:
  - [0.0, 0.0]    # 1
  - [0.0, 0.25]   # 2
  - [0.5, 0.0]    # 3
  - [0.5, 0.25]   # 4
tendons:
  - [1, 2]
  - [1, 3]
  - [2, 4]
  - [3, 4]
bars:
  - [1, 4]
  - [2, 3]
materials:
  steel: {density: 7801, youngs_modulus: 2.07e11, yield_stress: 4.0e8, damping: 12}
bar_sections:
  tube: {outer_radius: 10.0e-3, inner_radius: 7.0e-3}
tendon_sections:
  wire: {radius: 1.0e-3}
supports:
  - {node: 2, fixed: [x, y]}
  - {node: 1, fixed: [x]}
gravity: [0.0, -9.81]
integrity:
  min_tendon_force: {fraction_of_yield: 0.06}
  safety_factors: {tendon_yield: 0.7, bar_buckling: 0.7, bar_yield: 0.7}
checks:
  collision: false
