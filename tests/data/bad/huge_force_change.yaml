# expect: fraction_of_max_tendon_force: must be in [1e-09, 1] (got 1844674407370955)
name: thesis2d
description: 'Appendix A of the thesis: 6 bars, 22 tendons, 12 nodes. Node 2 fixed
  in x and y, node 1 in x (Section 5.1.1). Nodes 11 and 12 are held in x by the planner''s
  desired positions, not by joints; this gives 15 DOFs and 30 states (Section 5.2.3).'
dimension: 2
nodes:
- - 0.0
  - 0.0
- - 0.0
  - 0.25
- - 0.5
  - 0.0
- - 0.5
  - 0.25
- - 0.35
  - 0.0
- - 0.35
  - 0.25
- - 0.85
  - 0.0
- - 0.85
  - 0.25
- - 0.7
  - 0.0
- - 0.7
  - 0.25
- - 1.2
  - 0.0
- - 1.2
  - 0.25
tendons:
- - 1
  - 2
- - 1
  - 5
- - 2
  - 6
- - 1
  - 6
- - 2
  - 5
- - 5
  - 3
- - 6
  - 4
- - 6
  - 3
- - 5
  - 4
- - 3
  - 9
- - 4
  - 10
- - 3
  - 10
- - 4
  - 9
- - 9
  - 7
- - 10
  - 8
- - 9
  - 8
- - 10
  - 7
- - 7
  - 11
- - 8
  - 12
- - 11
  - 12
- - 7
  - 12
- - 8
  - 11
bars:
- - 1
  - 4
- - 2
  - 3
- - 5
  - 8
- - 6
  - 7
- - 9
  - 12
- - 10
  - 11
materials:
  steel:
    density: 7801
    youngs_modulus: 2.07e11
    yield_stress: 4.0e8
    damping: 12
bar_sections:
  tube:
    outer_radius: 0.01
    inner_radius: 0.007
tendon_sections:
  wire:
    radius: 0.001
defaults:
  bar_material: steel
  bar_section: tube
  tendon_material: steel
  tendon_section: wire
supports:
- node: 2
  fixed:
  - x
  - y
- node: 1
  fixed:
  - x
gravity:
- 0.0
- -9.81
integrity:
  min_tendon_force:
    fraction_of_yield: 0.06
  safety_factors:
    tendon_yield: 0.7
    bar_buckling: 0.7
    bar_yield: 0.7
checks:
  collision: false
controlled:
- 1y
- 3y
- 4y
- 5x
- 5y
- 6x
- 6y
- 7y
- 8y
- 9y
- 10y
- 11x
- 11y
- 12x
- 12y
plan:
  steps: 52
  shape:
    kind: second_order
    height: 0.05
    breakpoints:
    - 1.2
    - 1.35
    - 1.55
    - 1.7
    step: -0.01
    baseline: 0.0
    along: x
    across: y
    rows:
    - nodes:
      - 1
      - 3
      - 5
      - 7
      - 9
      - 11
      offset: 0.0
    - nodes:
      - 2
      - 4
      - 6
      - 8
      - 10
      - 12
      offset: 0.25
  desired_positions:
  - node: 11
    fixed:
    - x
  - node: 12
    fixed:
    - x
  objective:
    control_effort: 1.0
  constraints:
    min_tendon_length: 0.05
    max_force_change:
      fraction_of_max_tendon_force: 1844674407370955
    collision: false
