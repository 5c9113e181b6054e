"""The synth file: controller configuration and weighting filters (Sections 4.2.2, 5.3.1).

Every filter is first order, ``W(s) = (hf_gain s + dc_gain w_c) / (s + w_c)`` with
``w_c = 2 pi corner_hz``: a low-pass has ``hf_gain = 0`` (strictly proper), a
high-pass ``dc_gain = 0``. The same filter weights every channel of its signal.
Gains are in the units of the weighted signal's inverse (the objectives are
made dimensionless): positions and rest lengths in m, forces in N.

Every gain is 0 or in [1e-12, 1e12] and every corner frequency in [1e-6, 1e9] Hz: beyond
these the Riccati equations of the design are singular to working precision (a weight 1e24
times another), or a filter is faster than any sampled signal; the validation says so.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, NonNegativeFloat, NonNegativeInt, field_validator, model_validator

from tenscli.model.base import Strict, bounded

#: A filter gain is 0 (no direct or no static term) or within [MIN_GAIN, MAX_GAIN] (module docstring).
MIN_GAIN, MAX_GAIN = 1e-12, 1e12
#: Corner frequencies and frequency grids within [MIN_HZ, MAX_HZ] [Hz].
MIN_HZ, MAX_HZ = 1e-6, 1e9
Gain = bounded(MIN_GAIN, MAX_GAIN, "", zero=True)
Hertz = bounded(MIN_HZ, MAX_HZ, "Hz")
DampingFactor = bounded(1e-3, 1e3, "")
#: The most frequencies of a stored response grid, and the most states asked of an order reduction.
MAX_FREQUENCIES, MAX_ORDER = 10_000, 1_000_000


class Filter(Strict):
    """A first-order weighting filter ``(hf_gain s + dc_gain w_c) / (s + w_c)``."""

    dc_gain: Gain = Field(description=f"Gain at s = 0: 0 or in [{MIN_GAIN:g}, {MAX_GAIN:g}].")
    hf_gain: Gain = Field(0.0, description=f"Gain at s -> infinity (0: strictly proper low-pass): 0 or in "
                          f"[{MIN_GAIN:g}, {MAX_GAIN:g}].")
    corner_hz: Hertz = Field(description=f"Corner frequency w_c / 2 pi [Hz], in [{MIN_HZ:g}, {MAX_HZ:g}].")


def lowpass(gain: float, corner_hz: float) -> Filter:
    return Filter(dc_gain=gain, hf_gain=0.0, corner_hz=corner_hz)


def highpass(gain: float, corner_hz: float) -> Filter:
    return Filter(dc_gain=0.0, hf_gain=gain, corner_hz=corner_hz)


class Filters(Strict):
    """The weights of Fig. 4.5 / 5.16: input filters V (exogenous signals) and output filters W (objectives).

    The defaults are tuned for thesis2d (Section 5.3.1's procedure: input gains from the
    signals' expected sizes, corners from their spectra, output gains traded off in
    simulation). The gains of V_r, V_w and V_v keep the thesis's ratios of the signal
    sizes: p_ref O(1e-1), w O(1e-2), v O(1e-3), so ``V_w = 0.1 V_r`` and ``V_v = 0.01 V_r``
    (only the ratios matter: scaling every input filter alike leaves the H2 controller
    unchanged). At every
    thesis operating point the closed loop is stable with damping ratios >= 0.6 for the
    modes below 1000 Hz, and its fastest mode is 2.9 kHz.
    """

    reference: Filter = Field(lowpass(1e-3, 5.0), description="V_r on the position reference p_ref [m] (low-pass).")
    force_reference: Filter = Field(Filter(dc_gain=10.0, hf_gain=1e-2, corner_hz=5.0),
                                    description="V_F on the force reference F_t,ref [N] (two_dof only; biproper so D21 has full rank).")
    friction: Filter = Field(lowpass(1e-4, 2000.0), description="V_w on actuator friction, a rest-length disturbance [m] (low-pass).")
    noise: Filter = Field(highpass(1e-5, 1000.0), description="V_v on measurement noise [m] (high-pass; its direct term makes D21 full rank).")
    error: Filter = Field(lowpass(30.0, 1000.0), description="W_e on the tracking error e = p - p_ref [1/m] (low-pass).")
    force: Filter = Field(lowpass(1.0, 1000.0), description="W_F on Delta F = F_t - F_t,ref (low-pass); with scale_force the force is divided by E A / L_t0 first, so the gain is per m like the others.")
    effort: Filter = Field(highpass(1.0, 1000.0), description="W_u on the feedback effort u_fb [1/m] (high-pass; its direct term makes D12 full rank).")


class PlantReduction(Strict):
    """Plant order reduction before the design (:mod:`tenscli.synth.reduction`): modal truncation of the
    linear model with its DC gain kept, on one basis for every operating point."""

    method: Literal["none", "modal"] = Field("none", description="none: the design sees the whole linear model "
                                             "(the thesis); modal: only its slowest modes, the rest as a static term.")
    modes: int | None = Field(None, ge=1, le=MAX_ORDER, description="modal: plant states kept (a complex pair counts "
                              "twice, and is never split).")
    max_frequency_hz: Hertz | None = Field(None, description="modal: keep the modes below this frequency "
                                           f"at the first operating point [Hz], in [{MIN_HZ:g}, {MAX_HZ:g}].")

    @model_validator(mode="after")
    def _one_size(self) -> PlantReduction:
        given = (self.modes is not None) + (self.max_frequency_hz is not None)
        if self.method == "modal" and given != 1:
            raise ValueError("method modal needs exactly one of 'modes' and 'max_frequency_hz'")
        if self.method == "none" and given:
            raise ValueError("'modes' and 'max_frequency_hz' need method: modal")
        return self


class Robustness(Strict):
    """The parameter box of :mod:`tenscli.synth.robustness`: the nominal controller in the loop of the linear
    model at each corner (tendon E A, bar mass and tendon damping changed together)."""

    youngs_modulus: NonNegativeFloat = Field(0.1, lt=1.0, description="Relative change of the tendons' E A, +-: "
                                             "their axial stiffness E A / L_t0 and the rest-length input scale with it, "
                                             "the prestress is held.")
    bar_mass: NonNegativeFloat = Field(0.1, lt=1.0, description="Relative change of the bar masses, +- (M scales).")
    damping: tuple[DampingFactor, DampingFactor] = Field(
        (0.5, 2.0), description="Factors on the tendon damping, lowest and highest (C scales), each in [0.001, 1000].")

    @model_validator(mode="after")
    def _ordered(self) -> Robustness:
        if self.damping[0] > self.damping[1]:
            raise ValueError("damping: give the lowest factor first")
        return self


class Checks(Strict):
    """Analyses of the designed controllers beyond their own operating points (issue 18)."""

    interpolation_points: NonNegativeInt = Field(0, le=1000, description="Frozen loops checked between neighbouring "
                                                 "points (simulate --scheduling interpolate): plant and controller "
                                                 "interpolated at this many fractions of each interval (0: none).")
    robustness: Robustness | None = Field(None, description="Stability, damping and H2 norm of each point's loop at "
                                          "the corners of a parameter box (none: not checked).")


class SynthSpec(Strict):
    """What ``tenscli synth`` designs at every operating point."""

    configuration: Literal["one_dof", "two_dof"] = Field(
        "one_dof", description="one_dof: controller input p_ref - p (Fig. 4.3 b, 5.16; the thesis's choice); "
                               "two_dof: inputs p_ref, F_t,ref and the measurement separately (Fig. 4.5).")
    measurement: Literal["positions", "tendon_lengths"] = Field(
        "positions", description="positions: p_cont (Eq. 5.2); tendon_lengths: all L_t.")
    filters: Filters = Field(Filters(), description="The weighting filters.")
    plant_reduction: PlantReduction = Field(PlantReduction(), description="Plant order reduction before the design "
                                            "(default none); the controller is checked on the full linear model.")
    scale_force: bool = Field(True, description="Divide the force objective by E A / L_t0 per tendon (Section 5.3.1).")
    reduction: Literal["none", "minimal", "balanced"] = Field(
        "minimal", description="Controller order reduction for analysis and export: minimal realisation "
                               "(pole-zero cancellation, as the thesis) or balanced truncation.")
    balanced_order: int | None = Field(None, gt=0, le=MAX_ORDER, description="Order kept by balanced truncation "
                                       "(default: states above 1e-8 of the largest HSV).")
    checks: Checks = Field(Checks(), description="Interpolated-loop and robustness analyses (default: none).")
    response_points: list[int] | None = Field(
        None, description="Operating points (0-based) whose frequency responses S, T, PS are stored (default: first, middle, last).")
    frequencies_hz: tuple[Hertz, Hertz, int] = Field(
        (1.0, 1e4, 200), description=f"Frequency grid of the stored responses: from, to [Hz] (each in [{MIN_HZ:g}, "
                                     f"{MAX_HZ:g}], from below to), points (log-spaced, 2 to {MAX_FREQUENCIES:,}).")

    @field_validator("frequencies_hz")
    @classmethod
    def _grid(cls, grid: tuple[float, float, int]) -> tuple[float, float, int]:
        f0, f1, n = grid
        if not f0 < f1:
            raise ValueError(f"'from' must be below 'to' (got {f0:g}, {f1:g} Hz)")
        if not 2 <= n <= MAX_FREQUENCIES:
            raise ValueError(f"points must be in [2, {MAX_FREQUENCIES}] (got {n})")
        return grid
