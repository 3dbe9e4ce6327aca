"""Summary of a campaign: percentiles, probabilities of exceeding the base problem's bounds, and
which inputs drive each output (README, "Campaigns").

Two sensitivity measures, side by side:

* **standardized regression coefficients** (SRC) from the cases: the least-squares fit of the
  standardized output on the standardized inputs; beta_i is the change of the output, in its
  standard deviations, per standard deviation of input i, all others held; R^2 says how much
  a linear model explains (a low R^2 means the output is far from linear in the inputs, as
  Omega~ is near its zero at the CoP).
* **local derivatives** of the exact model at the nominal case, from the case kernel's CasADi
  Jacobian (cf. the paper's Figs. 4-6, which plot dOmega~/dphi and dOmega~/dC_ID):
  ``d omega_tilde_<joint> / d x`` and, because Omega~ = |N| / |P| has a kink where N = 0 (a
  plan at the CoP sits there), the first-order growth ``|dN_<joint>/dx| / |P|``, the slope at
  which Omega~ leaves zero. Both are also given times the input's standard deviation in the
  cases (``*_per_sd``), which makes inputs of different units comparable, and each input's
  share of the linearized variance sum_i |dN/dx_i|^2 sd_i^2 of the reaction impulse
  (``local_share``): near the CoP, where Omega~ is V-shaped and a linear fit of Omega~ explains
  little (R^2 ~ 0), this is the ranking to read.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from planner.uncertainty import Uncertainty, joint_names

from .cases import NominalImpact, _symbols, case_function, nominal_vector, z_names

PERCENTILES = (50, 90, 99)


def outputs_of_interest(robot, columns: dict, td_columns: dict | None = None) -> list[str]:
    """The columns the summary reports (Omega~ per joint, base jumps, time-domain peaks)."""
    names = [f"omega_tilde_{j}" for j in joint_names(robot)] + ["omega_tilde_max", "base_velocity_jump_norm_m_s"]
    names += ["base_angular_velocity_jump_norm_rad_s"] if "base_angular_velocity_jump_norm_rad_s" in columns \
        else ["base_rate_jump_abs_rad_s"]
    names = [n for n in names if n in columns or n == "base_rate_jump_abs_rad_s"]
    if td_columns:
        names += [k for k in td_columns if k.startswith("peak_reaction_")]
    return names


def _column(name: str, columns: dict, td_columns: dict | None) -> np.ndarray:
    if name == "base_rate_jump_abs_rad_s":
        return np.abs(np.asarray(columns["base_rate_jump_rad_s"], float))
    if name in columns:
        return np.asarray(columns[name], float)
    return np.asarray(td_columns[name], float)


def statistics(x: np.ndarray) -> dict:
    """p50, p90, p99, max, mean and the count of finite values."""
    x = np.asarray(x, float)
    f = x[np.isfinite(x)]
    if f.size == 0:
        return {"p50": None, "p90": None, "p99": None, "max": None, "mean": None, "cases": 0,
                "non_finite": int(x.size)}
    out = {f"p{p}": float(np.percentile(f, p)) for p in PERCENTILES}
    out.update(max=float(f.max()), mean=float(f.mean()), cases=int(f.size), non_finite=int(x.size - f.size))
    return out


def exceedance(robot, columns: dict, bounds: dict) -> dict:
    """Probability (share of the cases) of exceeding each bound of the base problem's guidelines."""
    out: dict = {}
    joints = joint_names(robot)
    n = len(columns.get("case", []))
    if n == 0:
        return out
    if "omega_bound" in bounds:
        b = list(bounds["omega_bound"])
        b = b * len(joints) if len(b) == 1 else b
        per = {}
        anyx = np.zeros(n, bool)
        for j, bj in zip(joints, b):
            x = np.asarray(columns[f"omega_tilde_{j}"], float) > bj
            per[j] = float(x.mean())
            anyx |= x
        out["omega_bound"] = {"bound": b, "probability": per, "probability_any": float(anyx.mean())}
    if "base_jump" in bounds:
        b = float(bounds["base_jump"][0])
        out["base_jump"] = {"bound_m_s": b, "probability": float(
            (np.asarray(columns["base_velocity_jump_norm_m_s"], float) > b).mean())}
    if "base_rate_jump" in bounds and "base_rate_jump_rad_s" in columns:
        b = float(bounds["base_rate_jump"][0])
        out["base_rate_jump"] = {"bound_rad_s": b, "probability": float(
            (np.abs(np.asarray(columns["base_rate_jump_rad_s"], float)) > b).mean())}
    return out


def src(inputs: dict[str, np.ndarray], y: np.ndarray) -> dict:
    """Standardized regression coefficients of y on the inputs (those that vary), and R^2."""
    names = [k for k, v in inputs.items() if np.std(v) > 0]
    ok = np.isfinite(y)
    if not names or ok.sum() < len(names) + 2 or np.std(y[ok]) == 0:
        return {"coefficients": {k: None for k in inputs}, "r2": None}
    X = np.column_stack([inputs[k][ok] for k in names])
    Xs = (X - X.mean(0)) / X.std(0)
    ys = (y[ok] - y[ok].mean()) / y[ok].std()
    beta, *_ = np.linalg.lstsq(Xs, ys, rcond=None)
    r2 = 1.0 - float(np.sum((ys - Xs @ beta) ** 2) / np.sum(ys**2))
    coef = {k: None for k in inputs}
    coef.update({k: float(b) for k, b in zip(names, beta)})
    return {"coefficients": coef, "r2": r2}


def local_derivatives(nominal: NominalImpact, uncertainty: Uncertainty, sds: dict[str, float]) -> dict:
    """d omega_tilde_<joint>/dx and |dN_<joint>/dx| / |P| at the nominal case, for every uncertain input x,
    from the CasADi Jacobian of the case kernel (and times the input's standard deviation)."""
    robot = nominal.robot
    f = case_function(nominal)
    z, theta, c = _symbols(nominal)
    out = f(z=z, theta=theta, c=c)
    zn = list(z_names(robot))
    names_p = list(uncertainty.parameter_names)
    cols, syms = [], []
    for inp in uncertainty.inputs:
        if inp.parameter is not None:
            cols.append(inp.column)
            syms.append(theta[names_p.index(inp.parameter)])
        elif inp.column in zn:
            cols.append(inp.column)
            syms.append(z[zn.index(inp.column)])
    if not cols:
        return {}
    x = ca.vertcat(*syms)
    d = nominal.dim
    J_om = ca.jacobian(out["omega"], x)
    J_N = ca.jacobian(out["N"], x)
    g = ca.Function("campaign_local", [z, theta, c], [J_om, J_N, out["impulse"]])
    # the nominal m_eff for a scaled impulse (1 otherwise) as the evaluator computes it
    from .engine import evaluator  # noqa: PLC0415

    ev = evaluator(nominal, 1, compile=False)
    cval = nominal_vector(nominal, ev.m_eff_nominal)
    Jo, JN, P = g(np.zeros(len(zn)), np.asarray(robot.parameter_values(), float), cval)
    Jo, JN, P = np.asarray(Jo), np.asarray(JN), float(P)
    res = {}
    for k, j in enumerate(joint_names(robot)):
        rows = {}
        for m, col in enumerate(cols):
            dN = JN[k * d:(k + 1) * d, m]
            sd = float(sds.get(col, 0.0))
            rows[col] = {"d_omega_tilde": float(Jo[k, m]), "growth": float(np.linalg.norm(dN) / P),
                         "d_omega_tilde_per_sd": float(Jo[k, m]) * sd, "growth_per_sd": float(np.linalg.norm(dN) / P) * sd}
        res[f"omega_tilde_{j}"] = rows
    return res


def summarize(nominal: NominalImpact, uncertainty: Uncertainty, columns: dict, td_columns: dict | None) -> dict:
    """The summary dict (statistics, exceedance, sensitivity) of a campaign's results."""
    robot = nominal.robot
    names = outputs_of_interest(robot, columns, td_columns)
    stats = {}
    for nm in names:
        stats[nm] = statistics(_column(nm, columns, td_columns))
    inputs = {c: np.asarray(columns[c], float) for c in uncertainty.columns if c in columns}
    sds = {c: float(np.std(v)) for c, v in inputs.items()}
    sens_src = {}
    for nm in names:
        if nm.startswith("peak_reaction_"):
            idx = np.asarray(td_columns["case"], int)
            pos = np.searchsorted(np.asarray(columns["case"], int), idx)
            xin = {c: v[pos] for c, v in inputs.items()}
            sens_src[nm] = src(xin, _column(nm, columns, td_columns))
        else:
            sens_src[nm] = src(inputs, _column(nm, columns, td_columns))
    local = local_derivatives(nominal, uncertainty, sds)
    shares = {}
    for nm, rows in local.items():
        # linearized variance of N_j: sum_i |dN_j/dx_i|^2 sd_i^2; each input's share of it
        w = {k: r["growth_per_sd"] ** 2 for k, r in rows.items()}
        tot = sum(w.values())
        shares[nm] = {k: (v / tot if tot > 0 else None) for k, v in w.items()}
    ranking = {}
    for nm, s in sens_src.items():
        co = {k: v for k, v in s["coefficients"].items() if v is not None}
        ranking[nm] = sorted(co, key=lambda k: -abs(co[k]))
    local_ranking = {nm: sorted((k for k, v in sh.items() if v is not None), key=lambda k: -sh[k])
                     for nm, sh in shares.items()}
    return {"statistics": stats, "exceedance": exceedance(robot, columns, nominal.bounds),
            "sensitivity": {"src": sens_src, "ranking": ranking, "local": local, "local_share": shares,
                            "local_ranking": local_ranking, "input_sd": sds}}


def csv_rows(summary: dict) -> list[list]:
    """Rows of summary.csv: output, p50, p90, p99, max, mean, cases."""
    rows = [["output", "p50", "p90", "p99", "max", "mean", "cases"]]
    for nm, s in summary["statistics"].items():
        rows.append([nm] + [s[k] for k in ("p50", "p90", "p99", "max", "mean", "cases")])
    return rows


def table(summary: dict) -> str:
    """The text table printed by ``preimpact campaign``."""
    lines = [f"{'output':<42} {'p50':>11} {'p90':>11} {'p99':>11} {'max':>11}"]

    def f(x):
        return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:11.4g}"

    for nm, s in summary["statistics"].items():
        lines.append(f"{nm:<42} {f(s['p50'])} {f(s['p90'])} {f(s['p99'])} {f(s['max'])}")
    ex = summary["exceedance"]
    if ex:
        lines.append("probability of exceeding the base problem's bounds:")
        if "omega_bound" in ex:
            e = ex["omega_bound"]
            per = ", ".join(f"{j} {p:.4f}" for j, p in e["probability"].items())
            lines.append(f"  omega_bound {e['bound']}: {per}; any joint {e['probability_any']:.4f}")
        for k, unit in (("base_jump", "bound_m_s"), ("base_rate_jump", "bound_rad_s")):
            if k in ex:
                lines.append(f"  {k} {ex[k][unit]:g}: {ex[k]['probability']:.4f}")
    rk = summary["sensitivity"]["ranking"]
    src_ = summary["sensitivity"]["src"]
    if rk:
        lines.append("sensitivity (standardized regression coefficients, largest first):")
        for nm, order in rk.items():
            if not nm.startswith("omega_tilde_") or not order:
                continue
            co = src_[nm]["coefficients"]
            r2 = src_[nm]["r2"]
            top = ", ".join(f"{k} {co[k]:+.3f}" for k in order[:4])
            lines.append(f"  {nm:<24} {top}  (R^2 {r2:.3f})" if r2 is not None else f"  {nm:<24} {top}")
    lr = summary["sensitivity"].get("local_ranking", {})
    if lr:
        sh = summary["sensitivity"]["local_share"]
        lines.append("sensitivity (exact model at the nominal case: share of the linearized variance of each joint's "
                     "reaction impulse):")
        for nm, order in lr.items():
            top = ", ".join(f"{k} {sh[nm][k]:.3f}" for k in order[:4])
            lines.append(f"  {nm:<24} {top}")
    return "\n".join(lines)
