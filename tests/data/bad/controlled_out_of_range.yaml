# expect: '13y': node 13 is out of range: nodes count from 1 to 12
# The 2-D Class 1 tensegrity structure of the thesis, Appendix A (Fig. 5.1, A.1):
# three crosses of two bars each, joined by horizontal tendons. Steel throughout.
name: thesis2d
description: >-
  Appendix A of the thesis: 6 bars, 22 tendons, 12 nodes. Node 2 fixed in x and y,
  node 1 in x (Section 5.1.1). Nodes 11 and 12 are held in x by the planner's desired
  positions, not by joints; this gives 15 DOFs and 30 states (Section 5.2.3).
dimension: 2
nodes:            # Table A.2 [m]
  - [0.0, 0.0]    # 1
  - [0.0, 0.25]   # 2
  - [0.5, 0.0]    # 3
  - [0.5, 0.25]   # 4
  - [0.35, 0.0]   # 5
  - [0.35, 0.25]  # 6
  - [0.85, 0.0]   # 7
  - [0.85, 0.25]  # 8
  - [0.7, 0.0]    # 9
  - [0.7, 0.25]   # 10
  - [1.2, 0.0]    # 11
  - [1.2, 0.25]   # 12
tendons:          # S_t, Appendix A
  - [1, 2]
  - [1, 5]
  - [2, 6]
  - [1, 6]
  - [2, 5]
  - [5, 3]
  - [6, 4]
  - [6, 3]
  - [5, 4]
  - [3, 9]
  - [4, 10]
  - [3, 10]
  - [4, 9]
  - [9, 7]
  - [10, 8]
  - [9, 8]
  - [10, 7]
  - [7, 11]
  - [8, 12]
  - [11, 12]
  - [7, 12]
  - [8, 11]
bars:             # S_b, Appendix A
  - [1, 4]
  - [2, 3]
  - [5, 8]
  - [6, 7]
  - [9, 12]
  - [10, 11]
materials:
  steel: {density: 7801, youngs_modulus: 2.07e11, yield_stress: 4.0e8, damping: 12}
bar_sections:
  tube: {outer_radius: 10.0e-3, inner_radius: 7.0e-3}
tendon_sections:
  wire: {radius: 1.0e-3}
defaults: {bar_material: steel, bar_section: tube, tendon_material: steel, tendon_section: wire}
supports:
  - {node: 2, fixed: [x, y]}
  - {node: 1, fixed: [x]}
gravity: [0.0, -9.81]
integrity:
  min_tendon_force: {fraction_of_yield: 0.06}
  safety_factors: {tendon_yield: 0.7, bar_buckling: 0.7, bar_yield: 0.7}
checks:
  collision: false   # planar: elements overlap by construction (Section 5.1.1)
# p_cont of Eq. (5.2): one free nodal direction per DOF (15)
controlled: [13y, 1y, 3y, 4y, 5x, 5y, 6x, 6y, 7y, 8y, 9y, 10y, 11x, 11y, 12x, 12y]

# The shape change of Section 5.1 (53 operating points). The thesis gives no values
# for h and x0..x3; these make the right end rise by 5 cm while the second-order shape
# travels from right to left at a constant Delta x of 1 cm (x0: 1.20 m -> 0.68 m).
plan:
  steps: 52
  shape:
    kind: second_order
    height: 0.05                          # h [m]
    breakpoints: [1.20, 1.35, 1.55, 1.70]  # x0..x3 at step 0 [m]
    step: -0.01                           # Delta x [m]
    baseline: 0.0
    along: x
    across: y
    rows:
      - {nodes: [1, 3, 5, 7, 9, 11], offset: 0.0}    # bottom row on the curve
      - {nodes: [2, 4, 6, 8, 10, 12], offset: 0.25}  # top row 0.25 m above it
  desired_positions:                      # Section 5.1.1: nodes 11 and 12 held in x
    - {node: 11, fixed: [x]}
    - {node: 12, fixed: [x]}
  objective: {control_effort: 1.0}        # Eq. (3.20)
  constraints:
    min_tendon_length: 0.05               # L_t,min [m]
    max_force_change: {fraction_of_max_tendon_force: 0.10}
    collision: false                      # planar (Section 5.1.1)
