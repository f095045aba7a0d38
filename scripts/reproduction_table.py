#!/usr/bin/env python3
"""Print the grains-vs-paper table of docs/reproduction.md from a figure
output tree (default runs/figures): every number with its seed scatter
(the `value ± error` of NAME_numbers.csv, the mean of the seeds and sd/sqrt(n))
and the runs' own error (`NAME_block_err`) beside it. A figure whose
numbers are missing is listed as not run.

    python3 scripts/reproduction_table.py [TREE]
"""
import csv
import os
import sys

tree = sys.argv[1] if len(sys.argv) > 1 else "runs/figures"


def numbers(fig):
    path = os.path.join(tree, fig, f"{fig}_numbers.csv")
    if not os.path.exists(path):
        return None
    out = {}
    with open(path) as f:
        for r in csv.DictReader(l for l in f if not l.startswith("#")):
            out[r["name"]] = (float(r["value"]), float(r["error"]))
    return out


def fmt(n, key, digits=3):
    if n is None or key not in n:
        return "not run"
    v, e = n[key]
    be = n.get(key + "_block_err")
    s = f"{v:.{digits}g} ± {e:.2g}"
    if be is not None and be[0] > 0:
        s += f" (runs' own {be[0]:.2g})"
    return s


cal, ell, f1, f2, f3, f4 = (numbers(f) for f in ("calibration", "ell", "fig1", "fig2", "fig3", "fig4"))
rows = [
    ("μ_c, μ_p = 0.4 (Lees–Edwards, used)", fmt(cal, "mu_c_frictional"), "≈ 0.26 (da Cruz 2005)"),
    ("μ_c, μ_p = 0.4 (walled cell)", fmt(cal, "mu_c_frictional_walled"), "—"),
    ("μ_c, μ_p = 0 (Lees–Edwards, used)", fmt(cal, "mu_c_frictionless"), "≈ 0.10 (Peyneau & Roux 2008)"),
    ("μ_c at which ℓ diverges (μ_c free)", fmt(ell, "mu_c_from_ell"), "—"),
    ("ν (ℓ = d√ν (1 − Y_b)^(−1/2))", fmt(ell, "nu"), "≈ 8"),
    ("ν with μ_c free", fmt(ell, "nu_free_mu_c"), "—"),
    ("free exponent of 1 − Y_b", fmt(ell, "exponent"), "−1/2"),
    ("fig1 δZ > 0 (fraction of bins)", fmt(f1, "dZ_positive_fraction"), "δZ > 0 everywhere"),
    ("fig2 Y_b", fmt(f2, "Y_b"), "0.9"),
    ("fig2 Y_m", fmt(f2, "Y_m"), "−0.5"),
    ("fig2 γ̇_m measured", fmt(f2, "gammadot_m"), "—"),
    ("fig2 γ̇_m, 1D solver (no free parameter)", fmt(f2, "gammadot_m_solver"), "\"excellent agreement\""),
    ("fig2 γ̇_m, analytic step solution", fmt(f2, "gammadot_m_step_theory"), ""),
    ("fig2 γ̇_m, solver from the homogeneous region's edges", fmt(f2, "gammadot_m_solver_homogeneous"), ""),
    ("fig2 χ² per bin of γ̇(z): from the crossings", fmt(f2, "theory_chi2_per_bin"), ""),
    ("fig2 χ² per bin of γ̇(z): from the homogeneous edges", fmt(f2, "theory_homogeneous_chi2_per_bin"), ""),
    ("fig3 linearity: spread of γ̇_m/γ̇_b over V at equal Y_m, Y_b held", fmt(f3, "linearity_at_equal_Ym_spread"), "1 (proportional)"),
    ("fig3 linearity: range of the speeds' mean Y_b, held", fmt(f3, "linearity_a_Y_b_range"), "0"),
    ("fig3 the same spread, buffers fixed (Y_b moves with V)", fmt(f3, "linearity_fixed_forcing_at_equal_Ym_spread"), "—"),
    ("fig3 range of the speeds' mean Y_b, buffers fixed", fmt(f3, "linearity_v_Y_b_range"), "—"),
    ("fig3 collapse: spread over H_b, γ̇_m/γ̇_b", fmt(f3, "collapse_spread_raw"), "—"),
    ("fig3 collapse: spread over H_b, γ̇_m/γ̇_B", fmt(f3, "collapse_spread_rescaled"), "1 (collapse)"),
    ("fig3 d ln\\|γ̇_m/γ̇_b\\| / d(1 − \\|Y_m\\|)", fmt(f3, "log_slope_vs_1_minus_Ym"), "< 0 (≈ exponential)"),
    ("fig4 hard: std of ⟨Γ̇⟩/γ̇", fmt(f4, "hard_std_mean"), "narrow gaussian"),
    ("fig4 soft: std of ⟨Γ̇⟩/γ̇", fmt(f4, "soft_std_mean"), "wide, stretched tails"),
    ("fig4 hard: excess kurtosis of ⟨Γ̇⟩", fmt(f4, "hard_kurtosis_mean"), "≈ 0"),
    ("fig4 soft: excess kurtosis of ⟨Γ̇⟩", fmt(f4, "soft_kurtosis_mean"), "> 0"),
    ("fig4 hard: most probable δΓ̇/γ̇", fmt(f4, "hard_sd_peak"), "≈ 10"),
    ("fig4 soft: time fraction with \\|⟨Γ̇⟩\\| ≥ 5γ̇", fmt(f4, "soft_event_fraction"), "events"),
]
print("| quantity | grains: mean of seeds ± seed SE (runs' own error) | paper |")
print("|---|---|---|")
for q, g, p in rows:
    print(f"| {q} | {g} | {p} |")
