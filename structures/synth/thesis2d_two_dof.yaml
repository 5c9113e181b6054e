# The two-degree-of-freedom H2 controller for the thesis example (Fig. 4.5, Section 4.2.2):
# `tenscli synth LIN.h5 this.yaml`. The built-in defaults, except the configuration and the reference
# filter, which must be biproper here (the filtered reference reaches the controller input: D21).
# In `tenscli simulate` the reference inputs are zero (the nonlinear feedforward realises the
# references) and the measurement block reads p_cont - p_ref. Every filter is first order,
#   W(s) = (hf_gain s + dc_gain w_c) / (s + w_c),  w_c = 2 pi corner_hz;
# a low-pass has hf_gain 0, a high-pass dc_gain 0.
# Inputs (V): sizes of the exogenous signals in SI units, corners at their spectra.
# Outputs (W): objectives per m (the force objective divided by E A / L_t0 first, Section 5.3.1).
configuration: two_dof        # inputs p_ref, F_t,ref and p_cont separately (Fig. 4.5)
measurement: positions        # p_cont, Eq. (5.2)
scale_force: true
filters:
  reference: {dc_gain: 1.0e-3, hf_gain: 1.0e-6, corner_hz: 5}    # V_r: biproper (two_dof: it reaches the controller input, D21)
  friction:  {dc_gain: 1.0e-4, hf_gain: 0.0, corner_hz: 2000}    # V_w: rest-length disturbance, broadband
  noise:     {dc_gain: 0.0, hf_gain: 1.0e-5, corner_hz: 1000}    # V_v: 0.01 V_r (the thesis's v/p_ref), high-pass
  error:     {dc_gain: 30.0, hf_gain: 0.0, corner_hz: 1000}      # W_e: tracking error up to 1 kHz
  force:     {dc_gain: 1.0, hf_gain: 0.0, corner_hz: 1000}       # W_F: tension kept near F_t,ref
  effort:    {dc_gain: 0.0, hf_gain: 1.0, corner_hz: 1000}       # W_u: effort above 1 kHz is expensive
reduction: minimal            # pole-zero cancellation as the thesis; or balanced, or none
