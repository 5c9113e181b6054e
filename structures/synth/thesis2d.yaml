# H2 controller design for the thesis example (Sections 4.2.2, 5.3.1): `tenscli synth LIN.h5 this.yaml`.
# These are the built-in defaults, written out. Every filter is first order,
#   W(s) = (hf_gain s + dc_gain w_c) / (s + w_c),  w_c = 2 pi corner_hz;
# a low-pass has hf_gain 0, a high-pass dc_gain 0.
# Inputs (V): sizes of the exogenous signals in SI units, corners at their spectra; the gains keep the
# thesis's ratios of the sizes (p_ref O(1e-1), w O(1e-2), v O(1e-3): V_w = 0.1 V_r, V_v = 0.01 V_r).
# Outputs (W): objectives per m (the force objective divided by E A / L_t0 first, Section 5.3.1).
configuration: one_dof        # controller input p_ref - p_cont (Fig. 4.3 b / 5.16), the thesis's choice
measurement: positions        # p_cont, Eq. (5.2)
scale_force: true
filters:
  reference: {dc_gain: 1.0e-3, hf_gain: 0.0, corner_hz: 5}       # V_r: mm-sized reference deviations, slow
  friction:  {dc_gain: 1.0e-4, hf_gain: 0.0, corner_hz: 2000}    # V_w: rest-length disturbance, broadband
  noise:     {dc_gain: 0.0, hf_gain: 1.0e-5, corner_hz: 1000}    # V_v: 0.01 V_r (the thesis's v/p_ref), high-pass
  error:     {dc_gain: 30.0, hf_gain: 0.0, corner_hz: 1000}      # W_e: tracking error up to 1 kHz
  force:     {dc_gain: 1.0, hf_gain: 0.0, corner_hz: 1000}       # W_F: tension kept near F_t,ref
  effort:    {dc_gain: 0.0, hf_gain: 1.0, corner_hz: 1000}       # W_u: effort above 1 kHz is expensive
reduction: minimal            # pole-zero cancellation as the thesis; or balanced, or none
