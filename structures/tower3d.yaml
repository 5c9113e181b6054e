# Form-found by target-shape form-finding (tenscli/formfind/target.py, once structures/make_tower.py);
# `tenscli generate tower stages=3 bar_radius=0.01` reproduces these nodes to 6e-10 m. Do not edit by hand.
name: tower3d
description: >-
  3-stage tower of stacked 3-bar prisms (Class 1): 9 bars, 42 tendons, 18 nodes, about
  1.04 m tall. Stage k owns nodes 6k+1..6k+3 (bottom B_k,i) and 6k+4..6k+6 (top
  T_k,i); bars B_k,i-T_k,i. Each stage's bottom triangle sits below the previous stage's top
  and interleaves with it. Nodes 1-3 stand on the ground, fixed in x, y, z. The shape carries
  a state of self-stress with every tendon in tension (see tenscli/generate/families.py, Tower).
dimension: 3
nodes:            # [m]
  - [0.15, 0.0, 0.0]   # 1 B_0,0
  - [-0.07499999999999997, 0.1299038105676658, 0.0]   # 2 B_0,1
  - [-0.07500000000000007, -0.12990381056766576, 0.0]   # 3 B_0,2
  - [-0.11299894238361533, 0.0907569260427839, 0.4148732550685971]   # 4 T_0,0
  - [-0.022098332017017292, -0.14323841760616862, 0.41487325490028304]   # 5 T_0,1
  - [0.13509727425751653, 0.052481491880154094, 0.41487325460437763]   # 6 T_0,2
  - [-0.1270706864871736, -0.08129007775012656, 0.30844531290287835]   # 7 B_1,0
  - [0.1339346153866644, -0.0694014036923978, 0.30844531307966727]   # 8 B_1,1
  - [-0.006863928891929979, 0.15069148103519184, 0.3084453121559208]   # 9 B_1,2
  - [0.1466743871478621, -0.006979938184538, 0.7347214937890619]   # 10 T_1,0
  - [-0.06729238986885816, 0.1305137146762772, 0.7347214938793845]   # 11 T_1,1
  - [-0.07938199748184968, -0.12353377643738497, 0.7347214934195387]   # 12 T_1,2
  - [0.07628414237870176, 0.1270458591675746, 0.6242858800054291]   # 13 B_2,0
  - [-0.14816701244994682, 0.002541075817743771, 0.6242858805479249]   # 14 B_2,1
  - [0.07188287046543508, -0.12958693464044568, 0.624285879928047]   # 15 B_2,2
  - [-0.12928481094552663, -0.08004871020792677, 1.0365146449059484]   # 16 T_2,0
  - [0.13396662206060186, -0.07193957546694671, 1.036514645412577]   # 17 T_2,1
  - [-0.004681811206305066, 0.15198828550138208, 1.0365146454987746]   # 18 T_2,2
tendons:
  - [1, 6]
  - [2, 4]
  - [3, 5]
  - [7, 12]
  - [8, 10]
  - [9, 11]
  - [13, 18]
  - [14, 16]
  - [15, 17]
  - [16, 17]
  - [17, 18]
  - [18, 16]
  - [4, 7]
  - [5, 8]
  - [6, 9]
  - [4, 9]
  - [5, 7]
  - [6, 8]
  - [4, 12]
  - [5, 10]
  - [6, 11]
  - [4, 11]
  - [5, 12]
  - [6, 10]
  - [1, 9]
  - [2, 7]
  - [3, 8]
  - [10, 13]
  - [11, 14]
  - [12, 15]
  - [10, 15]
  - [11, 13]
  - [12, 14]
  - [10, 18]
  - [11, 16]
  - [12, 17]
  - [10, 17]
  - [11, 18]
  - [12, 16]
  - [7, 15]
  - [8, 13]
  - [9, 14]
bars:
  - [1, 4]
  - [2, 5]
  - [3, 6]
  - [7, 10]
  - [8, 11]
  - [9, 12]
  - [13, 16]
  - [14, 17]
  - [15, 18]
materials:
  steel: {density: 7801, youngs_modulus: 2.07e11, yield_stress: 4.0e8, damping: 12}
bar_sections:
  tube: {outer_radius: 10.0e-3, inner_radius: 7.0e-3}
tendon_sections:
  wire: {radius: 1.0e-3}
defaults: {bar_material: steel, bar_section: tube, tendon_material: steel, tendon_section: wire}
supports:
  - {node: 1, fixed: [x, y, z]}
  - {node: 2, fixed: [x, y, z]}
  - {node: 3, fixed: [x, y, z]}
gravity: [0.0, 0.0, -9.81]
integrity:
  min_tendon_force: {fraction_of_yield: 0.06}
  safety_factors: {tendon_yield: 0.7, bar_buckling: 0.7, bar_yield: 0.7}
checks:
  collision: true
