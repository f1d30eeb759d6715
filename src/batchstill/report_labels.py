"""The report's words: the labels and units of the metrics its tables show, the run names, the
glossary and the paper's startup values (:mod:`batchstill.report` builds the document)."""

from __future__ import annotations

#: Human label and unit of every metric a table shows.
METRIC_LABELS = {
    "x_D_end": ("x_D at the end", "–"), "x_B_end": ("x_B at the end", "–"),
    "x_D_asymptote": ("x_D at total-reflux steady state", "–"),
    "steady_state_min": ("time to steady state", "min"), "Vy_at_tp": ("V_NT·y_NT at t_p", "mol/min"),
    "kB_at_tp": ("k_B at t_p", "–"), "tray_holdup_mean_at_tp": ("mean tray holdup at t_p", "mol"),
    "total_rel_error": ("total moles, largest relative drift", "–"),
    "ethanol_rel_error": ("ethanol moles, largest relative drift", "–"),
    "ise": ("ISE of x_D", "min"), "iae": ("IAE of x_D", "min"), "max_abs_error": ("largest |x_Dsp − x_D|", "–"),
    "reflux_total_variation": ("reflux total variation Σ|ΔR|", "mol/min"),
    "time_at_reflux_bound_min": ("time with R at 0 or R_max", "min"),
    "time_at_total_reflux_min": ("time with R at the condensate (total reflux)", "min"),
    "time_at_bound_min": ("time with R at a bound: 0, R_max or the condensate (total reflux)", "min"),
    "reflux_swings": ("swings of R from one bound to the other", "–"),
    "drum_holdup_range_pct": ("drum holdup range", "% of nominal"),
    "drum_at_minimum_min": ("time with the drum at its minimum", "min"),
    "distillate_mol": ("distillate collected", "mol"), "distillate_purity": ("distillate purity", "–"),
    "distillate_on_spec_mol": ("distillate on specification (|x_D − x_Dsp| ≤ 0.005)", "mol"),
    "distillate_at_spec_mol": ("distillate in cuts that meet their set point (average ≥ x_Dsp − 0.005)", "mol"),
    "energy_used_kJ": ("energy used in production", "kJ"),
    "conservation_ethanol_rel_error": ("ethanol moles, largest relative drift", "–"),
    "Vy_rmse": ("V_NT·y_NT estimate RMSE", "mol/min"), "kB_rmse": ("k_B estimate RMSE", "–"),
    "Vy_settle_min": ("V_NT·y_NT estimate settles (5 %) after", "min"),
    "kB_settle_min": ("k_B estimate settles (5 %) after", "min"),
}
PAPER_STARTUP = {"x_D_end": 0.87, "steady_state_min": 140.0, "Vy_at_tp": 118.12, "kB_at_tp": 2.395}
RUN_KEYS = ("ise", "iae", "max_abs_error", "reflux_total_variation", "time_at_reflux_bound_min",
            "time_at_total_reflux_min", "time_at_bound_min", "reflux_swings", "drum_holdup_range_pct", "drum_at_minimum_min", "distillate_mol",
            "distillate_on_spec_mol", "distillate_at_spec_mol", "distillate_purity", "energy_used_kJ", "x_D_end",
            "conservation_ethanol_rel_error")
RUN_NAMES = {"gmc_ase": "GMC–ASE (paper)", "cgmc_ase": "cascade GMC", "pi": "PI (paper gains)",
             "pi_tuned": "PI, tuned", "open_loop": "open loop", "pi_physical_sign": "PI, physical sign"}

GLOSSARY = (
    ("GMC", "generic model control (Lee & Sullivan 1988): a control law that inverts a process model so that "
            "the controlled variable follows a chosen first-order trajectory, x' = K1 e + K2 ∫e."),
    ("ASE", "adaptive state estimator: the paper's observer (Farza et al. 1998) that estimates the poorly "
            "known V_NT·y_NT and k_B from temperatures."),
    ("GMC–ASE", "the paper's controller: GMC (eq. 20) fed by the ASE."),
    ("cgmc_ase", "our cascade GMC: an outer GMC on the drum sets a target for the top tray, an inner GMC on "
                 "the top tray sets the reflux; its unknowns are estimated by Farza observers (docs/cgmc.md)."),
    ("PI", "proportional-integral controller; `pi` has the paper's gains, `pi_tuned` is tuned like cgmc_ase."),
    ("V_NT·y_NT", "the ethanol flow in the vapour leaving the top tray [mol/min]: what the condenser receives."),
    ("k_B", "the still's K-value y_B/x_B [–]."),
    ("x_D, x_B", "ethanol mole fractions in the reflux drum (distillate) and the still pot."),
    ("t_p", "the end of the total-reflux startup and the start of production (140 min)."),
    ("ISE, IAE", "integral of the squared / absolute error of x_D against its set point [min]."),
    ("total variation", "Σ|ΔR| over the control samples: how much the reflux command moves [mol/min]."),
    ("drum_model", "`physical`: the drum conserves ethanol; `paper_eq19`: the paper's eq. 19 taken literally."),
)
