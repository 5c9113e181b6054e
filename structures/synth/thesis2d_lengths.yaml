# H2 controller design for the thesis example measuring every tendon length L_t instead of p_cont
# (Section 4.2.2's alternative): `tenscli synth LIN.h5 this.yaml`. The built-in defaults, except the
# measurement and the noise filter. With the purely high-pass noise weight of the defaults (no noise at
# DC on 22 lengths of 15 minimal coordinates) the Riccati equations have no stabilising solution (at
# point 4 of the thesis plan); a floor of 1e-7 m at DC makes them solvable. Above 1 kHz the weight is
# 1e-6 (0.001 V_r): with the defaults' 1e-5 this loop cuts the RMS error over 0.3 s of the plan 9.6 x,
# not 18 x. Every filter is first order,
#   W(s) = (hf_gain s + dc_gain w_c) / (s + w_c),  w_c = 2 pi corner_hz;
# a low-pass has hf_gain 0, a high-pass dc_gain 0.
# Inputs (V): sizes of the exogenous signals in SI units, corners at their spectra.
# Outputs (W): objectives per m (the force objective divided by E A / L_t0 first, Section 5.3.1).
configuration: one_dof        # controller input L_t,ref - L_t (Fig. 4.3 b with the lengths measured)
measurement: tendon_lengths   # all L_t (Eq. 2.4); the reference is L_t of p_ref
scale_force: true
filters:
  reference: {dc_gain: 1.0e-3, hf_gain: 0.0, corner_hz: 5}       # V_r: mm-sized reference deviations, slow
  friction:  {dc_gain: 1.0e-4, hf_gain: 0.0, corner_hz: 2000}    # V_w: rest-length disturbance, broadband
  noise:     {dc_gain: 1.0e-7, hf_gain: 1.0e-6, corner_hz: 1000}    # V_v: um sensor noise above 1 kHz, 0.1 um below
  error:     {dc_gain: 30.0, hf_gain: 0.0, corner_hz: 1000}      # W_e: tracking error up to 1 kHz
  force:     {dc_gain: 1.0, hf_gain: 0.0, corner_hz: 1000}       # W_F: tension kept near F_t,ref
  effort:    {dc_gain: 0.0, hf_gain: 1.0, corner_hz: 1000}       # W_u: effort above 1 kHz is expensive
reduction: minimal            # pole-zero cancellation as the thesis; or balanced, or none
