"""The statistical claim tests C1–C16 (vvsteer.comparisons.reproduce.claims) on synthetic, paper-like results.

No simulation: ``build_results(paper_spec())`` turns condition means into per-run values,

    value = condition mean × (1 + crn · z_study[run] + noise · z_condition[run])

(``lead_s``, a signed time, gets the same terms additively in seconds), so every claim holds on the baseline.
Each claim is then checked twice more, changing only what the claim is about: with its effect reversed (the
verdict must be ``fails``) and with its effect inside the noise (the verdict must not be ``holds``). A derived
case evaluates only its own claim (``evaluate_one``), which keeps the file fast.
"""
from __future__ import annotations

import functools
import json
import zlib

import numpy as np
import pytest

from vvsteer.comparisons.reproduce.claims import CLAIMS, Resampler, decide, evaluate_claims, interpolated_argmin
from vvsteer.model import SteeringConfig

ALPHAS = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)
AL = np.array(ALPHAS)
MECHS = ("none", "A", "B", "C", "D", "E", "F")
CONT_MECHS = ("none", "A", "B", "C", "E")
METRICS = ("J_path", "J_steer", "lead_s", "W_vis", "yaw_gain", "ves_noise_deg_s")
CONES = (42.5, 52.5, 62.5)
SIGMA_VES = (0.5, 1.0, 1.5)
SIGMA_BOTH = (0.25, 0.5, 1.0)
IDS = [f"C{i}" for i in range(1, 17)]
K_STEER = {"intermittent": 10.0, "continuous": 0.1}  # SteeringConfig.k_steer_effective defaults

# grids: the α = 1 (k, K) grid, and the adapted-gain / visual-weight grids of C, D and F
GRID_k0 = [50.0 * i for i in range(1, 15)]                                    # 50 … 700
GRID_K0 = [1.5, 1.6, 1.7, 1.8, 1.9, 1.96, 2.0, 2.04, 2.08, 2.12, 2.2, 2.3, 2.4, 2.6]
GRID_K_C = GRID_K0 + [2.8, 3.0]
GRID_k_D = [50.0 * i for i in range(2, 21)]                                   # 100 … 1000
GRID_W_F = [round(0.1 * i, 1) for i in range(11)]                             # 0 … 1


def _parabola(a_star, depth, base=1.0):
    """base · (1 + depth · (α − α*)²) over ALPHAS."""
    return base * (1.0 + depth * (AL - a_star) ** 2)


def _defaults(J_path, J_steer):
    """One condition's curves: the given costs, every other metric at its α = 1 value for no adaptation."""
    return {"J_path": np.asarray(J_path, float), "J_steer": np.asarray(J_steer, float),
            "lead_s": np.linspace(0.10, -0.15, 6), "W_vis": np.full(6, 0.5), "yaw_gain": np.ones(6),
            "ves_noise_deg_s": np.full(6, 0.5)}


def paper_spec() -> dict:
    """Condition means (and grid optima) of a results set on which every claim C1–C16 holds.

    ``spec["curves"][(study, key, mech)][metric]`` is the mean over ``ALPHAS``; the rest are the optima of the
    grids, the visual weights' convergence and the noise levels. Every call returns fresh arrays: a test changes
    any of them, then calls ``build_results``.
    """
    cur = {}
    # --- main study (intermittent driver), key "-"
    jp = {"none": [0.30, 0.18, 0.115, 0.085, 0.09, 0.10],
          "A": [0.12, 0.10, 0.092, 0.085, 0.088, 0.10],
          "B": [0.105, 0.103, 0.102, 0.101, 0.100, 0.10],
          "C": [0.13, 0.105, 0.095, 0.087, 0.089, 0.10],
          "D": [0.14, 0.11, 0.097, 0.088, 0.090, 0.10],
          "E": [0.13, 0.105, 0.095, 0.087, 0.089, 0.10],
          "F": [0.12, 0.10, 0.092, 0.085, 0.088, 0.10]}
    js = {"none": [3.0, 2.2, 1.6, 1.3, 1.1, 1.0],
          "A": [1.6, 1.4, 1.25, 1.15, 1.05, 1.0],
          "B": [1.5, 1.35, 1.2, 1.1, 1.05, 1.0],
          "C": [1.8, 1.5, 1.3, 1.15, 1.05, 1.0],
          "D": [1.8, 1.5, 1.3, 1.15, 1.05, 1.0],
          "E": [1.8, 1.5, 1.3, 1.15, 1.05, 1.0],
          "F": [1.6, 1.4, 1.25, 1.15, 1.05, 1.0]}
    W_A = np.array([0.95, 0.90, 0.80, 0.70, 0.60, 0.50])
    for m in MECHS:
        c = _defaults(jp[m], 0.01 * np.array(js[m]))
        if m == "none":
            c["yaw_gain"] = np.array([0.30, 0.50, 0.70, 0.85, 0.93, 1.0])
        elif m == "B":
            c["ves_noise_deg_s"] = 0.5 / np.maximum(AL, 0.2)
        else:
            c["yaw_gain"] = np.array([0.90, 0.95, 0.97, 0.98, 0.99, 1.0])
        if m in ("A", "F"):
            c["W_vis"] = W_A.copy()
        c["lead_s"] = np.linspace(0.10, -0.15, 6) if m != "A" else np.array([0.03, 0.02, 0.0, -0.04, -0.09, -0.15])
        cur[("main", "-", m)] = c
    # --- cone spacing: J_path optimum α* lower for shorter spacing
    for D, a_star in zip(CONES, (0.52, 0.62, 0.72)):
        for m, base in (("none", 0.10), ("A", 0.095)):
            cur[("cone_spacing", f"{D:g}", m)] = _defaults(_parabola(a_star, 1.5, base),
                                                          0.01 * np.array(js["none" if m == "none" else "A"]))
    # --- σ_ves: interior optima, smaller α range and lower α* as σ_ves rises
    for s, a_star, depth, base in zip(SIGMA_VES, (0.7, 0.6, 0.5), (2.0, 1.4, 1.0), (0.10, 0.11, 0.12)):
        for m, f in (("none", 1.0), ("A", 0.95)):
            cur[("sigma_ves", f"{s:g}", m)] = _defaults(_parabola(a_star, depth, base * f),
                                                       0.01 * np.array(js["none" if m == "none" else "A"]))
    # --- σ_vis = σ_ves scaled together: same shape, level ∝ σ
    for s in SIGMA_BOTH:
        for m in ("none", "A"):
            cur[("sigma_both", f"{s:g}", m)] = _defaults(np.array(jp[m]) * s / 0.5, 0.01 * np.array(js[m]) * s / 0.5)
    # --- continuous driver: none's J_steer rises, interior J_path optimum; adapted J_steer flat
    for m in CONT_MECHS:
        if m == "none":
            c = _defaults([0.25, 0.15, 0.11, 0.09, 0.092, 0.10], [2.5, 2.0, 1.6, 1.3, 1.1, 1.0])
        else:
            c = _defaults([0.12, 0.10, 0.092, 0.087, 0.09, 0.10], [1.05, 1.04, 1.03, 1.02, 1.01, 1.0])
        cur[("continuous", "-", m)] = c
    return {
        "curves": cur,
        # α = 1 (k, K) grid: J_tot = J0 · (1 + c_k ((k − k*)/300)² + c_K ((K − K*)/0.3)²)
        "initial": {"k_opt": 300.0, "K_opt": 2.04, "curv": (1.0, 1.0), "J0": 0.2},
        # adapted grids at every α (C: K_s, D: k, F: W_vis); F's optimum defaults to the W_vis of A
        "C_K_opt": 2.04 + 0.5 * (1.0 - AL), "C_curv": 1.0,
        "D_k_opt": 300.0 + 400.0 * (1.0 - AL), "D_curv": 1.0,
        "F_W_opt": None, "F_curv": 2.0,
        # W_vis of A: W(i) = W_A + (0.5 − W_A) · rate^i after i runs; reported runs i = n_conv … (+ offset)
        "W_conv_rate": 0.1, "W_report_offset": 0.0,
        "n_runs": 30, "n_grid_runs": 20, "n_convergence_runs": 2,
        # relative per-run terms (common to a study's run index / independent), lead_s in seconds, W_vis relative
        "crn": 0.05, "noise": 0.02, "lead_crn_s": 0.01, "lead_noise_s": 0.01, "W_noise": 0.005, "W_hist_noise": 0.002,
        "seed": 7,
    }


@functools.cache
def _z(seed: int, name: str, shape) -> np.ndarray:
    """Standard normals depending only on (seed, name): changing one curve leaves every other draw alone
    (cached and read-only: the derived cases reuse the baseline's draws)."""
    z = np.random.default_rng([seed, zlib.crc32(name.encode())]).standard_normal(shape)
    z.flags.writeable = False
    return z


def build_results(spec: dict | None = None) -> dict:
    """A JSON-like ``results`` dict (the layout of ``Reproduction.results``) from ``paper_spec()``-like means."""
    sp = paper_spec() if spec is None else spec
    n, ng, nc, seed = sp["n_runs"], sp["n_grid_runs"], sp["n_convergence_runs"], sp["seed"]
    crn, noise = sp["crn"], sp["noise"]

    def runs(study, cond, metric, mean):
        zc, zi = _z(seed, f"crn:{study}", n), _z(seed, f"{cond}:{metric}", n)
        if metric == "lead_s":
            return mean + sp["lead_crn_s"] * zc + sp["lead_noise_s"] * zi
        if metric == "W_vis":
            return mean * (1.0 + sp["W_noise"] * zi)
        return mean * (1.0 + crn * zc + noise * zi)

    def grid(name, values, opt, curv, scale, J0=0.2, set_name="select:main"):
        v = np.asarray(values, float)
        mean = J0 * (1.0 + curv * ((v - opt) / scale) ** 2)
        zc, zi = _z(seed, f"crn:{set_name}", ng), _z(seed, f"grid:{name}", (v.size, ng))
        return (mean[:, None] * (1.0 + crn * zc[None] + noise * zi)).tolist()

    studies = {}
    for (study, key, mech), cur in sp["curves"].items():
        k_steer = K_STEER["continuous" if study == "continuous" else "intermittent"]
        rows = []
        for i, a in enumerate(ALPHAS):
            cond = f"{study}/{key}/{mech}/{a:g}"
            row = {"mechanism": mech, "alpha": a, "skipped": None}
            for metric in METRICS:
                r = runs(study, cond, metric, float(cur[metric][i]))
                row[f"{metric}_runs"] = r.tolist()
                row[metric] = float(np.mean(r))
            jt = np.asarray(row["J_path_runs"]) + k_steer * np.asarray(row["J_steer_runs"])
            row["J_tot_runs"], row["J_tot"] = jt.tolist(), float(jt.mean())
            if mech == "A" and study == "main":
                W, w0, q = float(cur["W_vis"][i]), 0.5, sp["W_conv_rate"]
                steps = np.arange(nc + n + 1)
                hist = W + (w0 - W) * q ** steps
                hist[1:] *= 1.0 + sp["W_hist_noise"] * _z(seed, f"{cond}:W_hist", nc + n)
                offset = np.broadcast_to(sp["W_report_offset"], AL.shape)[i]
                rep = hist[nc:nc + n] + offset + W * sp["W_noise"] * _z(seed, f"{cond}:W_rep", n)
                row["W_vis_history"] = hist.tolist()
                row["W_vis_runs"], row["W_vis"] = rep.tolist(), float(rep.mean())
            if study == "main" and mech in ("C", "D", "F"):
                if mech == "C":
                    vals, g = {"K_s": GRID_K_C}, grid(cond, GRID_K_C, sp["C_K_opt"][i], sp["C_curv"], 0.3)
                elif mech == "D":
                    vals, g = {"k": GRID_k_D}, grid(cond, GRID_k_D, sp["D_k_opt"][i], sp["D_curv"], 300.0)
                else:
                    W_opt = sp["curves"][("main", "-", "A")]["W_vis"][i] if sp["F_W_opt"] is None else sp["F_W_opt"][i]
                    vals, g = {"W_vis": GRID_W_F}, grid(cond, GRID_W_F, W_opt, sp["F_curv"], 1.0)
                row["grid"] = {"names": list(vals), "values": vals, "J_tot_runs": g, "n_select_runs": ng}
            rows.append(row)
        studies.setdefault(study, {}).setdefault(key, {})[mech] = rows

    ini = sp["initial"]
    kk, KK = np.meshgrid(GRID_k0, GRID_K0, indexing="ij")
    ck, cK = ini["curv"]
    mean0 = ini["J0"] * (1.0 + ck * ((kk - ini["k_opt"]) / 300.0) ** 2 + cK * ((KK - ini["K_opt"]) / 0.3) ** 2)
    J0 = mean0[..., None] * (1.0 + crn * _z(seed, "crn:select:initial_grid", ng)
                             + noise * _z(seed, "grid:initial", kk.shape + (ng,)))
    return {
        "settings": {"name": "synthetic", "n_runs": n, "n_grid_runs": ng, "n_convergence_runs": nc,
                     "alphas": list(ALPHAS), "cone_spacings_m": list(CONES), "sigma_ves_deg_s": list(SIGMA_VES),
                     "sigma_both_deg_s": list(SIGMA_BOTH), "grid_k": GRID_k0, "grid_K": GRID_K0, "grid_W": GRID_W_F},
        "config": SteeringConfig().to_dict(),
        "config_continuous": SteeringConfig(driver="continuous").to_dict(),
        "seed": {"entropy": 2018},
        "initial": {"k": ini["k_opt"], "K_s": ini["K_opt"],
                    "grid": {"values": {"k": GRID_k0, "K_s": GRID_K0}, "J_tot_runs": J0.tolist()}},
        "studies": studies,
    }


def claims_of(results) -> dict:
    return {c["id"]: c for c in evaluate_claims(results)}


def evaluate_one(results, cid: str) -> dict:
    """``evaluate_claims`` restricted to one claim (the claims are independent; this keeps the file fast)."""
    (out,) = evaluate_claims(results, ids=[cid])
    assert out["id"] == cid
    return out


def _sub(claim: dict, name_part: str) -> dict:
    hits = [s for s in claim["subtests"] if name_part in s["name"]]
    assert len(hits) == 1, (name_part, [s["name"] for s in claim["subtests"]])
    return hits[0]


def _show(claim: dict) -> str:
    return "\n".join(f"  {s['verdict']:9s} {s['effect']:+.4f} [{s['ci_low']:+.4f}, {s['ci_high']:+.4f}] "
                     f"{'(extra) ' if s['spec_extra'] else ''}{s['name']}" for s in claim["subtests"])


# ----------------------------------------------------------------------------------- baseline
@pytest.fixture(scope="module")
def baseline():
    return build_results()


@pytest.fixture(scope="module")
def baseline_claims(baseline):
    return evaluate_claims(baseline)


def test_baseline_all_claims_hold(baseline_claims):
    claims = baseline_claims
    assert [c["id"] for c in claims] == IDS
    for c in claims:
        assert "error" not in c["measured"], (c["id"], c["measured"])
        assert c["subtests"], c["id"]
        counted = [s for s in c["subtests"] if not s["spec_extra"]]
        assert counted and all(s["verdict"] == "holds" for s in counted), f"{c['id']}\n{_show(c)}"
        assert c["verdict"] == "holds" and c["holds"] is True, c["id"]
        for s in c["subtests"]:
            assert s["ci_low"] <= s["ci_high"] and s["se"] >= 0
            assert s["ci_low"] - 4 * s["se"] - 1e-9 <= s["effect"] <= s["ci_high"] + 4 * s["se"] + 1e-9


def test_baseline_is_deterministic(baseline, baseline_claims):
    again = build_results()
    assert again == baseline
    v1 = [(c["id"], [s["ci_low"] for s in c["subtests"]]) for c in baseline_claims]
    v2 = [(c["id"], [s["ci_low"] for s in c["subtests"]]) for c in evaluate_claims(again)]
    assert v1 == v2


# ----------------------------------------------------------------------------------- derived cases
def _c(sp, study, mech, key="-"):
    return sp["curves"][(study, key, mech)]


# --- reversed effects: the claim's verdict must be "fails"
def rev_c1(sp):  # the α = 1 optimum at (600, 1.5) instead of (300, 2.04)
    sp["initial"].update(k_opt=600.0, K_opt=1.5)


def rev_c2(sp):  # steering cost two orders of magnitude above the path cost (k_steer·J_steer / J_path = 100)
    for m in MECHS:
        _c(sp, "main", m)["J_steer"] *= 100.0


def rev_c3(sp):  # the bias does not disappear with (A): its gain at 0.4 is that of none
    _c(sp, "main", "A")["yaw_gain"][2] = 0.70


def rev_c4_counteract(sp):  # (A) and (B) raise both costs at 0.4 above none's
    for m in ("A", "B"):
        for metric in ("J_path", "J_steer"):
            _c(sp, "main", m)[metric][2] = 1.2 * _c(sp, "main", "none")[metric][2]


def rev_c4_alignment(sp):  # apexes later with (A) at 0.4 than without adaptation at 1
    _c(sp, "main", "A")["lead_s"][2] = -0.30


def rev_c5(sp):  # J_steer rises more with (A) than without adaptation
    none = _c(sp, "main", "none")["J_steer"]
    _c(sp, "main", "A")["J_steer"] = none[-1] + 2.0 * (none - none[-1])


def rev_c6(sp):  # J_path peaks at 0.6 / 0.8 instead of dipping, for none, A, C, D, E
    for m in ("none", "A", "C", "D", "E"):
        j = _c(sp, "main", m)["J_path"]
        j[3] = j[4] = 1.15 * max(j[2], j[5])


def rev_c7(sp):  # (B)'s J_path varies by 80 % over α
    _c(sp, "main", "B")["J_path"] = 0.10 * (1.0 + 0.8 * (1.0 - AL))


def rev_c8(sp):  # adapted gains fall below the α = 1 optimum
    sp["C_K_opt"] = 2.04 - 0.4 * (1.0 - AL)
    sp["D_k_opt"] = 300.0 - 200.0 * (1.0 - AL)


def rev_c9(sp):  # the J_tot-optimal W_vis of (F) far from (A)'s (0.2 at every α)
    sp["F_W_opt"] = np.full(6, 0.2)


def rev_c10(sp):  # slow convergence: the reported W keeps drifting far from the weight after the 2 runs
    sp["W_conv_rate"] = 0.8


def rev_c11(sp):  # the optimum moves *higher* for shorter spacing
    for D, a_star in zip(CONES, (0.72, 0.62, 0.52)):
        for m, base in (("none", 0.10), ("A", 0.095)):
            _c(sp, "cone_spacing", m, f"{D:g}")["J_path"] = _parabola(a_star, 1.5, base)


def rev_c12_shape(sp):  # at σ = 1 the curves tilt: log J changes by 0.8 over α
    for m in ("none", "A"):
        for metric in ("J_path", "J_steer"):
            _c(sp, "sigma_both", m, "1")[metric] = _c(sp, "sigma_both", m, "1")[metric] * np.exp(0.8 * (1.0 - AL))


def rev_c12_level(sp):  # the curves move *down* as the noise rises
    for s in SIGMA_BOTH:
        for m in ("none", "A"):
            c = _c(sp, "sigma_both", m, f"{s:g}")
            c["J_path"], c["J_steer"] = c["J_path"] * (0.5 / s) ** 2, c["J_steer"] * (0.5 / s) ** 2


def rev_c13(sp):  # the optimum shifts *higher* as σ_ves rises (ranges still shrink)
    for s, a_star, depth, base in zip(SIGMA_VES, (0.5, 0.6, 0.7), (4.0, 1.4, 0.5), (0.10, 0.11, 0.12)):
        for m, f in (("none", 1.0), ("A", 0.95)):
            _c(sp, "sigma_ves", m, f"{s:g}")["J_path"] = _parabola(a_star, depth, base * f)


def rev_c14(sp):  # continuous (A): J_steer varies by 80 % over α
    _c(sp, "continuous", "A")["J_steer"] = 1.0 + 0.8 * (1.0 - AL)


def rev_c15(sp):  # (B) reproduces the sub-unity optimum (none's dip)
    _c(sp, "main", "B")["J_path"] = _c(sp, "main", "none")["J_path"].copy()


def rev_c16(sp):  # the path phase shifts *later* as α falls
    _c(sp, "main", "none")["lead_s"] = np.linspace(-0.40, -0.15, 6)


REVERSED = [("C1", rev_c1), ("C2", rev_c2), ("C3", rev_c3), ("C4", rev_c4_counteract), ("C4", rev_c4_alignment),
            ("C5", rev_c5), ("C6", rev_c6), ("C7", rev_c7), ("C8", rev_c8), ("C9", rev_c9), ("C10", rev_c10),
            ("C11", rev_c11), ("C12", rev_c12_shape), ("C12", rev_c12_level), ("C13", rev_c13), ("C14", rev_c14),
            ("C15", rev_c15), ("C16", rev_c16)]


# --- effects inside the noise: (mutation, sub-test it targets, expected claim verdict or None = only "not holds")
NOISY = 0.30  # relative independent per-run noise of the noise cases


def noise_c1(sp):  # no (k, K) preference left: a flat grid under 30 % noise
    sp["initial"]["curv"] = (0.0, 0.0)
    sp["noise"] = NOISY


def noise_c2(sp):  # k_steer·J_steer / J_path = 10^0.5, the edge of "similar magnitude", under 30 % noise
    for m in MECHS:
        _c(sp, "main", m)["J_steer"] *= 10 ** 0.5
    sp["noise"] = NOISY


def noise_c3(sp):  # (A)'s gain at 0.4 at the threshold 0.9; the yaw gain's run-to-run noise 30 %
    _c(sp, "main", "A")["yaw_gain"][2] = 0.90
    sp["noise"] = NOISY


def noise_c4(sp):  # lead(A, 0.4) at the 0.05 s edge of "aligned", with 0.1 s of per-run noise on the lead
    _c(sp, "main", "A")["lead_s"][2] = 0.05
    sp["lead_noise_s"] = 0.10


def noise_c5(sp):  # (A)'s J_steer rises as much as none's, under 30 % noise
    _c(sp, "main", "A")["J_steer"] = _c(sp, "main", "none")["J_steer"].copy()
    sp["noise"] = NOISY


def noise_c6(sp):  # no dip: J_path(0.6) = J_path(0.8) = min(J(0.4), J(1)), under 30 % noise
    for m in ("none", "A", "C", "D", "E"):
        j = _c(sp, "main", m)["J_path"]
        j[3] = j[4] = min(j[2], j[5])
    sp["noise"] = NOISY


def noise_c7(sp):  # (B)'s relative J_path range exactly 0.2, under 30 % noise
    _c(sp, "main", "B")["J_path"] = 0.10 * (1.0 + 0.2222 * (1.0 - AL))
    sp["noise"] = NOISY


def noise_c8(sp):  # the adapted optima stay at the α = 1 optimum, under 30 % noise
    sp["C_K_opt"], sp["D_k_opt"] = np.full(6, 2.04), np.full(6, 300.0)
    sp["noise"] = NOISY


def noise_c9(sp):  # at α = 1 (F)'s optimum placed so that J_tot at W_A = 0.5 is 5 % above the minimum, 10 % noise
    sp["F_W_opt"] = _c(sp, "main", "A")["W_vis"].copy()
    sp["F_W_opt"][-1] = 0.5 - np.sqrt(0.05 / sp["F_curv"])
    sp["noise"] = 0.10


def noise_c10(sp):  # converged after one run; at α = 0.6 the reported W 0.02 (the tolerance) above it; 5 % W noise
    sp["W_conv_rate"], sp["W_noise"] = 0.0, 0.05
    sp["W_report_offset"] = np.where(AL == 0.6, 0.02, 0.0)


def noise_c11(sp):  # the same optimum α* = 0.62 for every spacing, under 30 % noise
    for D in CONES:
        for m, base in (("none", 0.10), ("A", 0.095)):
            _c(sp, "cone_spacing", m, f"{D:g}")["J_path"] = _parabola(0.62, 1.5, base)
    sp["noise"] = NOISY


def noise_c12(sp):  # none's J_path no longer moves up from σ = 0.5 to 1 (the same curve), under 30 % noise
    _c(sp, "sigma_both", "none", "1")["J_path"] = _c(sp, "sigma_both", "none", "0.5")["J_path"].copy()
    sp["noise"] = NOISY


def noise_c13(sp):  # the same optimum α* = 0.6 at every σ_ves (ranges still shrink), under 30 % noise
    for s, depth, base in zip(SIGMA_VES, (2.0, 1.4, 1.0), (0.10, 0.11, 0.12)):
        for m, f in (("none", 1.0), ("A", 0.95)):
            _c(sp, "sigma_ves", m, f"{s:g}")["J_path"] = _parabola(0.6, depth, base * f)
    sp["noise"] = NOISY


def noise_c14(sp):  # continuous none's J_steer flat, under 30 % noise
    _c(sp, "continuous", "none")["J_steer"] = np.ones(6)
    sp["noise"] = NOISY


def noise_c15(sp):  # (B)'s dip exactly 5 %, under 30 % noise
    j = _c(sp, "main", "B")["J_path"]
    j[:] = 0.105
    j[3] = j[4] = 0.10
    sp["noise"] = NOISY


def noise_c16(sp):  # no phase shift: lead flat at −0.15 s, with 0.1 s of per-run noise
    _c(sp, "main", "none")["lead_s"] = np.full(6, -0.15)
    sp["lead_noise_s"] = 0.10


NOISE = [("C1", noise_c1, "k0 - 300"), ("C2", noise_c2, "intermittent:"), ("C3", noise_c3, "gain(A, 0.4)"),
         ("C4", noise_c4, "lead(A, 0.4) within"), ("C5", noise_c5, "of none minus that of A "),
         ("C6", noise_c6, "none: J_path dip"), ("C7", noise_c7, "relative range"),
         ("C8", noise_c8, "C: mean over alpha"), ("C9", noise_c9, "alpha = 1: J_tot"),
         ("C10", noise_c10, "alpha = 0.6:"), ("C11", noise_c11, "none: alpha*(62.5 m) - alpha*(42.5 m)"),
         ("C12", noise_c12, "none, J_path: alpha-mean of log J_path at sigma 1 minus at 0.5"),
         ("C13", noise_c13, "none: alpha*(0.5) - alpha*(1.5)"), ("C14", noise_c14, "relative slope"),
         ("C15", noise_c15, "B: J_path dip"), ("C16", noise_c16, "slope")]


def _derived(mutate, cid):
    sp = paper_spec()
    mutate(sp)
    return evaluate_one(build_results(sp), cid)


@pytest.mark.parametrize("cid,mutate", REVERSED, ids=[f"{c}-{f.__name__}" for c, f in REVERSED])
def test_reversed_effect_fails(cid, mutate):
    c = _derived(mutate, cid)
    assert c["verdict"] == "fails", f"{cid}\n{_show(c)}"
    assert any(s["verdict"] == "fails" and not s["spec_extra"] for s in c["subtests"])


# At a null or a threshold a 95 % sub-test decides wrongly now and then: over 40 other seeds the targeted sub-test
# of each case below was undecided in 85–100 % of draws (C7's relative range and C9's regret, both biased upwards
# by noise, "fail" ~15–20 % of the time; C6's dip, min of two noisy means against one, "holds" ~10 %).
# At this file's fixed seed every case is undecided except C13, whose null α* contrast (none) draws a false
# "fails" here (a 1-in-60 event over seeds); it is kept, not hidden by choosing another seed.
NOT_UNDECIDED_AT_THIS_SEED = {"C13"}


@pytest.mark.parametrize("cid,mutate,target", NOISE, ids=[c for c, _, _ in NOISE])
def test_effect_inside_noise_is_not_holds(cid, mutate, target):
    c = _derived(mutate, cid)
    s = _sub(c, target)
    assert c["verdict"] != "holds", f"{cid}\n{_show(c)}"
    assert s["verdict"] != "holds", f"{cid}: {target}\n{_show(c)}"
    assert s["ci_low"] < s["ci_high"]
    if cid not in NOT_UNDECIDED_AT_THIS_SEED:
        assert c["verdict"] == "undecided", f"{cid}\n{_show(c)}"
        assert s["verdict"] == "undecided", f"{cid}: {target}\n{_show(c)}"


def test_c8_uninformative_grid_does_not_hold():
    """C8 compares the gains selected at alpha < 1 with the same search at alpha = 1, so a grid that carries
    no information (the selection only averages grid values) gives no effect."""
    sp = paper_spec()
    sp["C_curv"] = sp["D_curv"] = 0.0  # flat adapted-gain grids: only noise decides the selection
    c = evaluate_one(build_results(sp), "C8")
    assert all(s["verdict"] != "holds" for s in c["subtests"] if not s["spec_extra"]), _show(c)


def test_reversed_and_noise_cases_cover_every_claim():
    assert sorted({c for c, _ in REVERSED}, key=IDS.index) == IDS
    assert [c for c, _, _ in NOISE] == IDS


def test_claim_table_and_selection(baseline, baseline_claims):
    """One rule per claim in the table, in order; deciding a subset gives the same numbers as the whole."""
    assert list(CLAIMS) == IDS and all(CLAIMS[c].id == c and callable(CLAIMS[c].evaluate) for c in IDS)
    assert len({CLAIMS[c].evaluate for c in IDS}) == len(IDS)
    some = evaluate_claims(baseline, ids=["C16", "C3"])
    assert [c["id"] for c in some] == ["C3", "C16"]
    full = {c["id"]: c for c in baseline_claims}
    for c in some:
        assert [s["effect"] for s in c["subtests"]] == [s["effect"] for s in full[c["id"]]["subtests"]]
        assert [s["ci_low"] for s in c["subtests"]] == [s["ci_low"] for s in full[c["id"]]["subtests"]]
    with pytest.raises(ValueError, match="C17"):
        evaluate_claims(baseline, ids=["C17"])


# ----------------------------------------------------------------------------------- primitives
@pytest.mark.parametrize("op,thr,lo,hi,expected", [
    (">", 0.0, 0.1, 0.5, "holds"), (">", 0.0, -0.5, -0.1, "fails"), (">", 0.0, -0.1, 0.1, "undecided"),
    (">", 0.0, 0.0, 0.1, "undecided"), (">", 0.0, -0.1, 0.0, "fails"),
    (">=", 0.0, 0.0, 0.1, "holds"), (">=", 0.0, -0.5, -0.1, "fails"), (">=", 0.0, -0.1, 0.1, "undecided"),
    (">=", 0.0, -0.1, 0.0, "undecided"),
    ("<", 1.0, 0.2, 0.9, "holds"), ("<", 1.0, 1.1, 1.5, "fails"), ("<", 1.0, 0.9, 1.1, "undecided"),
    ("<", 1.0, 0.9, 1.0, "undecided"), ("<", 1.0, 1.0, 1.2, "fails"),
    ("<=", 1.0, 0.9, 1.0, "holds"), ("<=", 1.0, 1.1, 1.5, "fails"), ("<=", 1.0, 0.9, 1.1, "undecided"),
    ("<=", 1.0, 1.0, 1.2, "undecided"),
    ("within", (-1.0, 1.0), -0.5, 0.5, "holds"), ("within", (-1.0, 1.0), -1.0, 1.0, "holds"),
    ("within", (-1.0, 1.0), 1.5, 2.0, "fails"), ("within", (-1.0, 1.0), -3.0, -1.5, "fails"),
    ("within", (-1.0, 1.0), 0.5, 1.5, "undecided"), ("within", (-1.0, 1.0), -1.5, -0.5, "undecided"),
    ("within", (-1.0, 1.0), -2.0, 2.0, "undecided"),
    (">", 0.0, float("nan"), 1.0, "undecided"), ("within", (-1.0, 1.0), 0.0, float("inf"), "undecided"),
])
def test_decide(op, thr, lo, hi, expected):
    assert decide(op, thr, lo, hi) == expected


def test_decide_unknown_op():
    with pytest.raises(ValueError):
        decide("!=", 0.0, 0.1, 0.2)


def test_resampler_determinism():
    a, b = Resampler(seed=11, n_boot=500), Resampler(seed=11, n_boot=500)
    wa1, wa2 = a.weights("report:main", 30), a.weights("select:main", 20)
    wb2, wb1 = b.weights("select:main", 20), b.weights("report:main", 30)  # other call order
    assert np.array_equal(wa1, wb1) and np.array_equal(wa2, wb2)
    assert wa1.shape == (30, 500) and np.allclose(wa1.sum(0), 1.0)
    assert np.allclose(wa1 * 30, np.round(wa1 * 30))  # multinomial counts / n
    assert not np.array_equal(a.weights("report:cone_spacing", 30), wa1)  # other set name
    assert not np.array_equal(Resampler(seed=12, n_boot=500).weights("report:main", 30), wa1)  # other seed
    assert a.weights("report:main", 29).shape == (29, 500)
    # paired: the same resampling for every condition of a set; point = plain mean; NaN runs left out
    x = np.random.default_rng(0).normal(size=(3, 30))
    p, boot = a.mean(x, "report:main")
    assert np.allclose(p, x.mean(-1)) and boot.shape == (3, 500)
    assert np.allclose(boot, x @ wa1)
    y = x.copy()
    y[0, 0] = np.nan
    py, _ = a.mean(y, "report:main")
    assert np.isclose(py[0], np.mean(x[0, 1:])) and np.allclose(py[1:], p[1:])
    with pytest.raises(ValueError):
        a.mean(np.ones((2, 1)), "report:main")


def test_interpolated_argmin():
    al = np.linspace(0.0, 1.0, 6)
    for vertex in (0.53, 0.31, 0.77, 0.6):
        assert float(interpolated_argmin(al, 2.0 + 3.0 * (al - vertex) ** 2)) == pytest.approx(vertex, abs=1e-12)
    assert float(interpolated_argmin(al, (al - 1.3) ** 2)) == 1.0   # minimum at the upper end
    assert float(interpolated_argmin(al, (al + 0.4) ** 2)) == 0.0   # … at the lower end
    assert float(interpolated_argmin(al, np.abs(al - 0.4))) == pytest.approx(0.4)  # kink on a grid point
    vertices = np.array([0.05, 0.33, 0.5, 0.71, 0.95, 1.2, -0.3])
    V = (al[:, None] - vertices[None, :]) ** 2          # (n_alpha, B)
    expected = np.clip(vertices, 0.0, 1.0)
    inner = (vertices > al[1]) & (vertices < al[-2])    # vertex between the 2nd and the 2nd-last grid point
    got = interpolated_argmin(al, V)
    assert got.shape == vertices.shape
    assert np.allclose(got[inner], expected[inner], atol=1e-12)
    assert np.allclose(got[vertices > 0.9], 1.0) and np.allclose(got[vertices < 0.1], 0.0)  # grid ends
    assert np.allclose(interpolated_argmin(al, V.T, axis=1), got)


# ----------------------------------------------------------------------------------- JSON round trip
def test_json_round_trip(baseline, baseline_claims):
    sp = paper_spec()
    rev_c6(sp)  # and a results set with a mix of verdicts
    noise_c16(sp)
    mixed = build_results(sp)
    for res, direct in ((baseline, baseline_claims), (mixed, evaluate_claims(mixed))):
        again = evaluate_claims(json.loads(json.dumps(res)))
        assert [c["verdict"] for c in again] == [c["verdict"] for c in direct]
        assert [[s["verdict"] for s in c["subtests"]] for c in again] == \
               [[s["verdict"] for s in c["subtests"]] for c in direct]
        assert [s["effect"] for c in again for s in c["subtests"]] == \
               pytest.approx([s["effect"] for c in direct for s in c["subtests"]], nan_ok=True)
        json.dumps(direct)  # the claims are JSON too
