# The regular 3-bar prism (Snelson simplex) at its stable twist of 150 degrees.
# Coordinates computed with Python (decimal.Decimal, 40 digits); short decimals (0.15, 0.075)
# are exact, the sqrt(3) terms are written to 18 significant digits:
#   R = 0.15 m, H = 0.30 m, a_i = 120*i degrees (i = 0, 1, 2)
#   b_i = [R cos(a_i), R sin(a_i), 0],  t_i = [R cos(a_i + 150), R sin(a_i + 150), H]
#   (cos/sin of multiples of 30 degrees taken exactly as 0, +-1/2, +-sqrt(3)/2, +-1;
#   checked against numpy R*cos/R*sin to 1e-16 m).
# Analytic self-stress: force densities ring : vertical : bar = 1 : sqrt(3) : -sqrt(3),
# i.e. forces ring : vertical : bar = R*sqrt(3) : sqrt(3)*L_v : -sqrt(3)*L_b.
name: prism3d
description: >-
  Regular 3-bar tensegrity prism (Snelson simplex), R = 0.15 m, H = 0.30 m, top
  triangle rotated 150 degrees against the bottom (the stable twist 90 + 180/3).
  Nodes 1-3 are the bottom b_0..b_2, nodes 4-6 the top t_0..t_2. Bars b_i-t_i; ring
  tendons in the bottom and top triangles; vertical tendons b_i-t_(i-1).
  Free-floating: no supports, no gravity.
dimension: 3
nodes:            # [m]
  - [0.15, 0.0, 0.0]   # 1 b_0
  - [-0.075, 0.129903810567665797, 0.0]   # 2 b_1
  - [-0.075, -0.129903810567665797, 0.0]   # 3 b_2
  - [-0.129903810567665797, 0.075, 0.3]   # 4 t_0
  - [0.0, -0.15, 0.3]   # 5 t_1
  - [0.129903810567665797, 0.075, 0.3]   # 6 t_2
tendons:
  - [1, 2]        # bottom ring
  - [2, 3]
  - [3, 1]
  - [4, 5]        # top ring
  - [5, 6]
  - [6, 4]
  - [1, 6]        # verticals b_i - t_(i-1)
  - [2, 4]
  - [3, 5]
bars:             # b_i - t_i
  - [1, 4]
  - [2, 5]
  - [3, 6]
materials:
  steel: {density: 7801, youngs_modulus: 2.07e11, yield_stress: 4.0e8, damping: 12}
bar_sections:
  tube: {outer_radius: 10.0e-3, inner_radius: 7.0e-3}
tendon_sections:
  wire: {radius: 1.0e-3}
defaults: {bar_material: steel, bar_section: tube, tendon_material: steel, tendon_section: wire}
integrity:
  min_tendon_force: {fraction_of_yield: 0.06}
  safety_factors: {tendon_yield: 0.7, bar_buckling: 0.7, bar_yield: 0.7}
checks:
  collision: true
