"""Generators of the paper's Table 1 and figures, one function per figure.

Each generator reads a problem file from ``problems/paper/`` (a ``robot:``
section and a ``figure:`` section, validated here), writes a PNG and the CSV
files behind it into an output directory, and returns a :class:`Artifact`
with the key numbers of the figure. No physics lives here: the closed forms
come from :mod:`dynamics.percussion`, the impulsive impact from
:class:`dynamics.Multibody`, the time-domain runs from
:mod:`planner.simulation` (see :func:`_simulate`).

CSV files have one header row naming each column with its unit as a key suffix
(``t_s``, ``reaction_joint2_local_x_N``, ``omega_tilde``: README "Conventions"), the
names taken from the robot, and hold exactly the numbers that are plotted; curves
are long format (one row per curve and sample). :func:`reproduce` is the library
call under ``preimpact reproduce``.
"""

from __future__ import annotations

import csv
import math
import os
import sys
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

os.environ.setdefault("MPLBACKEND", "Agg")
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.optimize import OptimizeResult  # noqa: E402

from dynamics import percussion as pc  # noqa: E402
from dynamics.errors import ConfigError, SolverError, excerpt  # noqa: E402
from dynamics.multibody import Multibody  # noqa: E402
from dynamics.robot import Robot  # noqa: E402
from dynamics.schema import RANGES, Node  # noqa: E402

from .config import ProblemFile  # noqa: E402
from .outputs import atomic_open, save_figure  # noqa: E402
from .simulation import ForcePulse, Scenario, check_work, simulate_many  # noqa: E402
from .vocabulary import Phase, Status, header  # noqa: E402

FIGURE_IDS = ("table1", "fig4", "fig5", "fig6", "fig10a", "fig10b", "fig10c", "fig11", "fig12")
CONTROLLERS = ("free", "ic2", "ic2-eq51", "ic2-ref")
"""Controllers a figure may name: planner.simulation names (ic2 = the ``cop`` law of eq. 52-53)."""


class FigureError(SolverError):
    """A figure that cannot be produced from its problem file (beyond a schema error)."""


@dataclass
class Artifact:
    """What one generator wrote and the numbers that summarise it."""

    name: str
    """Figure id, e.g. ``fig10a``."""
    source: str
    """Problem file it was generated from."""
    files: list[Path] = field(default_factory=list)
    """PNG and CSV files written."""
    key: dict[str, str] = field(default_factory=dict)
    """Key figures, label -> formatted value with unit (the printed summary)."""
    values: dict[str, float] = field(default_factory=dict)
    """The same key figures as numbers, keyed with their unit suffix (``l_cop_link1_m``)."""


# --------------------------------------------------------------------------- output helpers
def _write_csv(path: Path, header: list[str], rows) -> Path:
    """Write ``rows`` under ``header`` (names with their unit suffix); floats round-trip exactly (repr)."""
    with atomic_open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for row in rows:
            w.writerow([repr(float(x)) if isinstance(x, (float, np.floating)) else x for x in row])
    return path


def _save(fig, path: Path) -> Path:
    try:
        with warnings.catch_warnings():
            # long curves (many samples): matplotlib's note that placing the legend takes time
            warnings.filterwarnings("ignore", message="Creating legend with loc=\"best\"")
            fig.tight_layout()
            save_figure(fig, path, dpi=110)
    finally:
        plt.close(fig)
    return path


# --------------------------------------------------------------------------- spec reading
def _number_list(node: Node, kind: str, *, positive=False) -> tuple[float, ...]:
    vals = node.number_list(kind, positive=positive)
    if not vals:
        raise node.error(f"a non-empty list of numbers in {RANGES[kind].unit}")
    return vals


#: Fig. 4's derivative curves cost about 31 us per point (AD of eq. 7 per sample): 11 curves of
#: 100001 samples took 36 s (2 loaded cores); bounded like a simulation's estimated time.
FIG4_SECONDS_PER_POINT = 35e-6
#: Fig. 6's constant-angle lines: 6 lines of 100001 samples took 2.6 s more than at 401 (about 4.3 us per point).
FIG6_SECONDS_PER_POINT = 5e-6


def _check_points(pf: ProblemFile, points: int, seconds_per_point: float, what: str) -> None:
    """Refuse a figure whose estimated time exceeds planner.simulation.MAX_TIME; progress line above 5 s."""
    from .simulation import MAX_TIME, PROGRESS_AFTER  # noqa: PLC0415

    seconds = points * seconds_per_point
    if seconds > MAX_TIME:
        raise ConfigError(str(pf.path), "figure.samples", "a figure within the limits",
                          raw=f"expected a figure within {MAX_TIME:g} s (estimated), got {what}: about "
                              f"{seconds:.3g} s; use fewer samples or curves")
    if seconds > PROGRESS_AFTER:
        print(f"preimpact reproduce: {what}, estimated {seconds:.0f} s", file=sys.stderr, flush=True)


def _samples(fig: Node, default: int) -> int:
    return fig.child("samples", default).integer(lo=11, hi=100001)


def _figure_node(pf: ProblemFile, expected_id: str) -> Node:
    fig = pf.section("figure")
    if fig is None:
        raise ConfigError(str(pf.path), "figure", "a figure section",
                          raw="expected a figure section (id and its keys), got nothing (missing required section)")
    fig.mapping()
    fid = fig.child("id").string(FIGURE_IDS)
    if fid != expected_id:
        raise fig.child("id").error(f"{expected_id} (this generator's figure)")
    return fig


@dataclass(frozen=True)
class ImpactCase:
    """One impact of a sweep: where, at what angle, and its label in the outputs."""

    label: str
    point: float
    """Distance of the impact point from the impacted link's joint along its axis, m."""
    angle: float
    """Impact angle phi from the link axis (counter-clockwise), rad; pi/2 is normal."""
    at_cop: bool


@dataclass(frozen=True)
class ImpactSpec:
    """The validated ``state:`` and ``figure:`` sections of a time-domain figure (Figs. 10-12)."""

    q: tuple[float, ...]
    """Generalized coordinates at the impact (``state:``), m and rad."""
    v: tuple[float, ...]
    """Velocities at the impact, m/s and rad/s."""
    link: int
    """Struck link, 1-based (the last)."""
    cases: tuple[ImpactCase, ...]
    sweep: str
    """``point``, ``angle`` or ``none``: what varies between cases."""
    force: float
    """Force magnitude, N."""
    start: float
    """Pulse start, s."""
    duration: float
    """Pulse duration, s."""
    controllers: tuple[str, ...]
    reaction_joints: tuple[int, ...]
    """1-based joints whose reactions are plotted."""
    t_end: float
    """End of the simulation, s."""
    output_step: float
    """Output sample step, s."""


#: Keys of ``figure:`` (and of its ``impact:``) that earlier versions used.
RENAMED_FIGURE = {"q_deg": "state.q_deg", "step": "output_step_s", "dt_out": "output_step_s", "t_end": "t_end_s"}


def _point_values(node: Node, link, where_cop: float) -> list[tuple[float, bool]]:
    """``sweep.point:`` a list of distances (m) and ``cop`` -> [(m, is_cop)]."""
    if not isinstance(node.value, list) or not node.value:
        raise node.error("a non-empty list of distances in m along the link, or cop")
    out = []
    for sub in node.items():
        v = sub.value
        if v == "cop":
            out.append((where_cop, True))
        elif isinstance(v, str):
            raise sub.error("a distance in m from the link's joint, or cop (the link's CoP)")
        else:
            x = sub.number("body_offset", unit="m (or cop)", positive=True)
            if x > link.length + 1e-12:
                raise sub.error(f"a point on the link, at most its length {link.length:g} m")
            out.append((x, abs(x - where_cop) < 1e-12))
    return out


def _angle_deg(node: Node, value: float) -> float:
    if not 0.0 < value < 180.0:
        raise node.error("an impact angle in (0, 180) deg, measured from the link axis")
    return value


def _impact_spec(pf: ProblemFile, expected_id: str) -> ImpactSpec:
    from .blocks import RENAMED_IMPACT, read_impact, read_state, renamed  # noqa: PLC0415

    fig = _figure_node(pf, expected_id)
    renamed(fig, RENAMED_FIGURE, "figure")
    robot = pf.robot
    state_node = pf.section("state")
    if state_node is None:
        raise ConfigError(str(pf.path), "state", "a state section (q_deg: the joint angles at the impact)",
                          raw="expected a state section (q_deg: the joint angles at the impact), got nothing "
                              "(missing required section)")
    state = read_state(state_node, robot)
    state_node.done()
    imp_node = fig.child("impact").mapping()
    sweep_node = fig.optional("sweep")
    swept = None
    if sweep_node is not None:
        sweep_node.mapping()
        keys = [k for k in ("point", "angle_deg") if sweep_node.has(k)]
        if len(keys) != 1:
            raise sweep_node.error("one key, point or angle_deg, holding the list of values to sweep")
        swept = keys[0]
        if imp_node.has(swept):
            raise ConfigError(imp_node.source, f"{imp_node.key}.{swept}", f"no {swept} (figure.sweep.{swept} "
                              "gives its values)", imp_node.value[swept])
    if isinstance(imp_node.value.get("point"), list) or isinstance(imp_node.value.get("angle_deg"), list):
        key = "point" if isinstance(imp_node.value.get("point"), list) else "angle_deg"
        raise ConfigError(imp_node.source, f"{imp_node.key}.{key}", f"one value (a list of values to sweep goes "
                          f"under figure.sweep.{key})", imp_node.value[key])
    renamed(imp_node, RENAMED_IMPACT)
    for k, what in (("link", "the struck link"), ("force_N", "the force, N"), ("start_s", "the pulse start, s"),
                    ("duration_s", "the pulse duration, s")) + tuple(
            (k, w) for k, w in (("point", "the impact point, m or cop"), ("angle_deg", "the impact angle, deg"))
            if k != swept):
        if not imp_node.has(k):
            raise ConfigError(imp_node.source, f"{imp_node.key}.{k}", what,
                              raw=f"expected {what}, got nothing (missing required key)")
    imp = read_impact(imp_node, robot, allow=("link", "point", "angle_deg", "force_N", "start_s", "duration_s"))
    imp_node.done()
    link_node = imp_node.child("link")
    k = imp.link + 1
    if k != robot.n:
        raise link_node.error(f"the last link ({robot.n}): IC2 and the figures concern impacts on it")
    link = robot.links[k - 1]
    if link.cm_offset != 0.0:
        raise link_node.error("a link whose CM is on its axis (the paper's figures assume it)")
    if swept == "point":
        points = _point_values(sweep_node.child("point"), link, link.l_cop)
    else:
        pn = imp_node.child("point")
        if imp.point.kind == "cop":
            points = [(link.l_cop, True)]
        elif imp.point.kind == "along":
            points = _point_values(Node([pn.value], pn.source, pn.key), link, link.l_cop)
        else:
            raise pn.error("a distance in m from the link's joint, or cop")
    if swept == "angle_deg":
        an = sweep_node.child("angle_deg")
        angles = [_angle_deg(a, a.number("angle")) for a in an.items()] if isinstance(an.value, list) else []
        if not angles:
            raise an.error("a non-empty list of impact angles in deg")
    else:
        angles = [_angle_deg(imp_node.child("angle_deg"), math.degrees(imp.angle))]
    if sweep_node is not None:
        sweep_node.done()
    force, start, duration = imp.force, imp.start, imp.duration
    if force is None:
        raise imp_node.error("force_N (a force pulse; impulse_Ns is not a figure key)", key=f"{imp_node.key}.force_N")
    cn = fig.child("controllers")
    ctrl = tuple(c.string(CONTROLLERS) for c in cn.items())
    if not ctrl or len(set(ctrl)) != len(ctrl):
        raise cn.error(f"a non-empty list of distinct controllers from {', '.join(CONTROLLERS)}")
    if expected_id == "fig12" and not any(c.startswith("ic2") for c in ctrl):
        raise cn.error("a list naming an IC2 controller (Fig. 12 plots its torques)")
    if expected_id.startswith("fig10") and len(ctrl) != 1:
        raise cn.error("a single controller (Fig. 10 draws one curve per impact case)")
    rn = fig.child("reaction_joints")
    rj = tuple(_joint_number(j, robot) for j in rn.items())
    if not rj:
        raise rn.error(f"a non-empty list of joint names ({', '.join(robot.joint_names)})")
    t_end = fig.child("t_end_s").number("time", positive=True)
    step = fig.child("output_step_s").number("time", positive=True)
    if t_end < start + duration:
        raise fig.child("t_end_s").error(f"a time after the pulse ends ({start + duration:g} s)")
    if step > duration / 5:
        raise fig.child("output_step_s").error(f"a step at most a fifth of the pulse duration ({duration / 5:g} s)")
    fig.done()
    if swept == "angle_deg":
        (l, cop), sweep = points[0], "angle"
        cases = [ImpactCase(f"{a:g} deg", l, math.radians(a), cop) for a in angles]
    else:
        sweep = "point" if swept == "point" else "none"
        a = angles[0]
        cases = [ImpactCase("CoP %.4g m" % l if cop else f"{l:g} m", l, math.radians(a), cop) for l, cop in points]
    # every case under every controller: bounded before the first run (planner.simulation.check_work)
    probe = Scenario(q0=(), v0=(), t_end=t_end, dt_out=step, source=str(pf.path),
                     impact=ForcePulse(link=k, s=0.0, magnitude=force, duration=duration, t0=start))
    check_work(robot, probe, runs=len(cases) * len(ctrl), key="figure.t_end_s")
    return ImpactSpec(state.q, state.v, k, tuple(cases), sweep, force, start, duration, ctrl, rj, t_end, step)


def _joint_number(node: Node, robot) -> int:
    """A joint of ``reaction_joints``: its name (or its 1-based number), as a 1-based number."""
    if isinstance(node.value, str):
        if node.value not in robot.joint_names:
            raise node.error(f"a joint name ({', '.join(robot.joint_names)})")
        return robot.joint_names.index(node.value) + 1
    return node.integer(lo=1, hi=robot.n)


# --------------------------------------------------------------------------- closed-form figure specs
def _table1_spec(pf: ProblemFile) -> tuple[float, ...]:
    """``figure:`` of Table 1: the printed CoP column, m."""
    from .blocks import renamed  # noqa: PLC0415

    fig = _figure_node(pf, "table1")
    renamed(fig, {"printed_cop": "printed_cop_m"}, "figure")
    printed = fig.child("printed_cop_m").vector(pf.robot.n, "body_offset")
    fig.done()
    return printed


def _fig4_spec(pf: ProblemFile) -> tuple[tuple[float, ...], tuple[float, ...], int]:
    """``figure:`` of Fig. 4: C_ID curves, impact angles (deg), samples."""
    fig = _figure_node(pf, "fig4")
    cids = _number_list(fig.child("c_id"), "ratio")
    phis = _number_list(fig.child("phi_deg"), "angle")
    ns = _samples(fig, 181)
    fig.done()
    return cids, phis, ns


def _fig5_spec(pf: ProblemFile) -> tuple[float, int]:
    """``figure:`` of Fig. 5: the Omega~ bound and the samples."""
    fig = _figure_node(pf, "fig5")
    w = fig.child("omega_bound").number("ratio", unit="(Omega~ bound)", positive=True, hi=1.0)
    ns = _samples(fig, 361)
    fig.done()
    return w, ns


def _fig6_spec(pf: ProblemFile) -> tuple[float, tuple[float, ...], float, int, int]:
    """``figure:`` of Fig. 6: Omega~ bound, curve angles (deg), example angle (deg), link, samples."""
    fig = _figure_node(pf, "fig6")
    w = fig.child("omega_bound").number("ratio", unit="(Omega~ bound)", positive=True, hi=1.0)
    phis = _number_list(fig.child("phi_deg"), "angle")
    en = fig.child("example_phi_deg")
    ex = en.number("angle", lo=0.0, hi=90.0)
    k = fig.child("link").integer(lo=1, hi=pf.robot.n)
    ns = _samples(fig, 401)
    fig.done()
    pmin = pc.phi_min(w)
    if math.radians(ex) < pmin:
        raise en.error(f"an angle of at least phi_min = {math.degrees(pmin):.4g} deg for Omega~ = {w:g}")
    return w, phis, ex, k, ns


def validate_figure(pf: ProblemFile) -> str:
    """Validate the file's ``figure:`` section as its generator reads it, without generating; its id."""
    fid = figure_id(pf)
    spec = {"table1": _table1_spec, "fig4": _fig4_spec, "fig5": _fig5_spec, "fig6": _fig6_spec}
    if fid in spec:
        spec[fid](pf)
    else:
        _impact_spec(pf, fid)
    return fid


# --------------------------------------------------------------------------- Table 1
def table1(pf: ProblemFile, out: Path) -> Artifact:
    """Table 1: the links' CoP distances (eq. 12) and C_MD (eq. 41) against the printed CoP column."""
    printed = _table1_spec(pf)
    robot = pf.robot
    art = Artifact("table1", str(pf.path))
    rows = []
    for i, (link, p) in enumerate(zip(robot.links, printed), start=1):
        lc = pc.l_cop(link.mass, link.inertia, link.rho)
        rows.append([i, link.name, link.mass, link.inertia, link.joint_distance, link.rho, lc, p, lc - p,
                     pc.r_cop(link.mass, link.inertia, link.rho), pc.c_md(link.mass, link.inertia, link.rho)])
        art.values[f"l_cop_{link.name}_m"] = lc
        art.key[f"l_cop {link.name}"] = f"{lc:.4f} m (printed {p:g})"
    header = ["link_number", "link", "mass_kg", "inertia_cm_kgm2", "joint_distance_m", "cm_m",
              "l_cop_m", "l_cop_printed_m", "l_cop_minus_printed_m", "r_cop_m", "c_md"]
    art.files.append(_write_csv(out / "table1.csv", header, rows))
    f, ax = plt.subplots(figsize=(8, 1.2 + 0.4 * robot.n))
    ax.axis("off")
    cells = [["Base", f"{robot.base.mass:g}", f"{robot.base.inertia:g}", "N/A", "0", "-", "-", "-"]]
    cells += [[str(r[0]), f"{r[2]:g}", f"{r[3]:g}", f"{r[4]:g}", f"{r[5]:g}", f"{r[6]:.4f}", f"{r[7]:g}",
               f"{r[10]:.4f}"] for r in rows]
    ax.table(cellText=cells, colLabels=["Link", "Mass (kg)", "Inertia (kg m^2)", "Joint dist. (m)", "CM (m)",
                                        "CoP eq.12 (m)", "CoP printed (m)", "C_MD"], loc="center")
    ax.set_title(f"Table 1: physical characteristics of {robot.name}")
    art.files.append(_save(f, out / "table1.png"))
    return art


# --------------------------------------------------------------------------- Figs. 4-6 (closed forms)
def fig4(pf: ProblemFile, out: Path) -> Artifact:
    """Fig. 4: dOmega~/dphi against phi per C_ID (4a) and dOmega~/dC_ID against C_ID per phi (4b)."""
    cids, phis, ns = _fig4_spec(pf)
    _check_points(pf, ns * (len(cids) + len(phis)), FIG4_SECONDS_PER_POINT,
                  f"{len(cids)} + {len(phis)} curves x {ns} samples")
    art = Artifact("fig4", str(pf.path))
    phi_grid = np.linspace(0.0, 180.0, ns)
    cid_grid = np.linspace(0.0, 2.0, ns)
    # Fig. 4a: AD of eq. (7) with respect to phi (NaN at the cone point C_ID = 1, phi = 90 deg).
    da = np.array([pc.d_omega_d_phi(np.full(ns, c), np.radians(phi_grid)) for c in cids])
    db = np.array([pc.d_omega_d_cid(cid_grid, np.full(ns, math.radians(p))) for p in phis])
    art.files.append(_write_csv(out / "fig4a.csv", ["c_id", "phi_deg", "d_omega_d_phi_per_rad"],
                                [[c, x, y] for c, row in zip(cids, da) for x, y in zip(phi_grid, row)]))
    art.files.append(_write_csv(out / "fig4b.csv", ["phi_deg", "c_id", "d_omega_d_c_id"],
                                [[p, x, y] for p, row in zip(phis, db) for x, y in zip(cid_grid, row)]))
    f, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
    for c, row in zip(cids, da):
        a1.plot(phi_grid, row, label=f"C_ID = {c:g}", lw=2.2 if c == 1.0 else 1.2)
    a1.set(xlabel="impact angle phi (deg)", ylabel="dOmega~/dphi (1/rad)", title="(a) (C_ID and 2 - C_ID coincide)")
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3)
    for p, row in zip(phis, db):
        a2.plot(cid_grid, row, label=f"phi = {p:g} deg", lw=2.2 if p == 90.0 else 1.2)
    a2.set(xlabel="C_ID", ylabel="dOmega~/dC_ID (-)", title="(b)")
    a2.legend(fontsize=8)
    a2.grid(alpha=0.3)
    f.suptitle("Fig. 4: sensitivity of the non-dimensional reaction impulse, eq. (7)")
    art.files.append(_save(f, out / "fig4.png"))
    peak = [np.nanmax(np.abs(r)) for r in da]
    best = cids[int(np.argmax(peak))]
    art.values.update(c_id_max_sensitivity=best)
    art.key["4a: largest |dOmega~/dphi| on curve"] = f"C_ID = {best:g}"
    if 90.0 in phis:
        # At phi = 90 deg eq. (7) is |1 - C_ID|: slope magnitude 1 except on the cone point itself.
        row = np.abs(db[phis.index(90.0)])[np.abs(cid_grid - 1.0) > 1e-9]
        art.values.update(slope90_min=float(np.nanmin(row)), slope90_max=float(np.nanmax(row)))
        art.key["4b: |dOmega~/dC_ID| at phi = 90 deg"] = f"{np.nanmin(row):.4g} .. {np.nanmax(row):.4g}"
    return art


def fig5(pf: ProblemFile, out: Path) -> Artifact:
    """Fig. 5: the admissible (phi, C_ID) region for Omega~ <= bound, corrected eq. (39)."""
    w, ns = _fig5_spec(pf)
    art = Artifact("fig5", str(pf.path))
    pmin = pc.phi_min(w)
    phi = np.linspace(pmin, math.pi - pmin, ns)
    lo, hi = np.array([pc.c_id_range(p, w) for p in phi]).T
    art.files.append(_write_csv(out / "fig5.csv", ["phi_deg", "c_id_lower", "c_id_upper"],
                                np.column_stack([np.degrees(phi), lo, hi])))
    cmin, cmax = pc.c_id_max(w)
    f, ax = plt.subplots(figsize=(6.5, 4.5))
    ax.fill_between(np.degrees(phi), lo, hi, alpha=0.3, label=f"Omega~ <= {w:g}")
    ax.plot(np.degrees(phi), lo, "k", np.degrees(phi), hi, "k", lw=1)
    ax.plot([90, 90], [cmin, cmax], "o", color="C3", label=f"C_ID,max = {cmin:g}, {cmax:g} (eq. 38)")
    ax.plot([math.degrees(pmin), 180 - math.degrees(pmin)], [1, 1], "s", color="C2",
            label=f"phi_min = {math.degrees(pmin):.2f} deg (eq. 37)")
    ax.set(xlabel="impact angle phi (deg)", ylabel="C_ID", xlim=(0, 180), ylim=(0, 2),
           title=f"Fig. 5: feasible impacts for Omega~ = {w:g} (eq. 39, corrected)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    art.files.append(_save(f, out / "fig5.png"))
    art.values.update(phi_min_rad=pmin, c_id_max_minus=cmin, c_id_max_plus=cmax)
    art.key["phi_min"] = f"{math.degrees(pmin):.2f} deg"
    art.key["C_ID,max"] = f"{cmin:.4g} / {cmax:.4g}"
    return art


def fig6(pf: ProblemFile, out: Path) -> Artifact:
    """Fig. 6: Omega~(C_ID) on constant-angle lines, and the Section 3.3 example points."""
    w, phis, ex, k, ns = _fig6_spec(pf)
    _check_points(pf, ns * len(phis), FIG6_SECONDS_PER_POINT, f"{len(phis)} lines x {ns} samples")
    art = Artifact("fig6", str(pf.path))
    link = pf.robot.links[k - 1]
    cmd = pc.c_md(link.mass, link.inertia, link.rho)
    rcop = pc.r_cop(link.mass, link.inertia, link.rho)
    lcop = pc.l_cop(link.mass, link.inertia, link.rho)
    cid = np.linspace(0.0, 2.0, ns)
    curves = np.array([pc.omega_tilde(cid, np.full(ns, math.radians(p))) for p in phis])
    art.files.append(_write_csv(out / "fig6.csv", ["phi_deg", "c_id", "omega_tilde"],
                                [[p, x, y] for p, row in zip(phis, curves) for x, y in zip(cid, row)]))
    b, c = pc.c_id_range(math.radians(ex), w)
    a, d = pc.c_id_max(w)
    pts = {"A": (a, 90.0), "B": (b, ex), "C": (c, ex), "D": (d, 90.0), "H": (1.0, ex)}
    rows = []
    for name, (x, p) in pts.items():
        om = pc.omega_tilde(x, math.radians(p))
        # eq. (40): C_ID = 1 + C_MD r~ turns a C_ID into an impact point on the chosen link.
        rt = (x - 1.0) / cmd
        rows.append([name, x, p, om, rt, lcop + rt * rcop])
    art.files.append(_write_csv(out / "fig6_points.csv", ["point", "c_id", "phi_deg", "omega_tilde", "r_tilde",
                                                          "point_along_link_m"], rows))
    f, ax = plt.subplots(figsize=(7, 4.8))
    for p, row in zip(phis, curves):
        ax.plot(cid, row, lw=2 if p in (90.0, ex) else 1, label=f"phi = {p:g} deg")
    ax.axhline(w, color="k", ls="--", lw=1, label=f"Omega~ = {w:g}")
    for r in rows:
        ax.plot(r[1], r[3], "ko", ms=4)
        ax.annotate(f"{r[0]} ({r[1]:.3f})", (r[1], r[3]), textcoords="offset points", xytext=(4, 5), fontsize=8)
    ax.set(xlabel="C_ID", ylabel="Omega~", xlim=(0, 2), ylim=(0, 1.05),
           title=f"Fig. 6: feasible impacts; B, C at eq. (7) for phi = {ex:g} deg")
    ax.text(0.02, 0.02, "text of Sec. 3.3 reads 0.68 / 1.32 (misprint)", transform=ax.transAxes, fontsize=7)
    ax.legend(fontsize=7, loc="upper center", ncol=3)
    ax.grid(alpha=0.3)
    art.files.append(_save(f, out / "fig6.png"))
    art.values.update(c_id_b=b, c_id_c=c, point_b_m=rows[1][5], point_c_m=rows[2][5])
    art.key["B / C (eq. 7)"] = f"C_ID = {b:.4f} / {c:.4f}"
    art.key[f"admissible IP on link {k}"] = f"{rows[1][5]:.4f} .. {rows[2][5]:.4f} m"
    return art


# --------------------------------------------------------------------------- impact figures (10-12)
def _impact_geometry(robot: Robot, spec: ImpactSpec, case: ImpactCase):
    """q, v, the contact point in the link frame and the unit force direction (inertial)."""
    q = np.asarray(spec.q, float)
    theta = sum(q[2:3 + spec.link])  # absolute angle of the impacted link
    direction = np.array([math.cos(theta + case.angle), math.sin(theta + case.angle)])
    return q, np.asarray(spec.v, float), np.array([case.point, 0.0]), direction


def _impulse_case(mb: Multibody, spec: ImpactSpec, case: ImpactCase, controller: str) -> dict:
    """The exact impulsive impact (configuration frozen) for one case, as pulse-mean forces.

    Returns the local joint reaction forces averaged over the pulse (impulse /
    duration, N, 2 x n), the non-dimensional reaction impulses (n) and the IC2
    torque impulses divided by the duration (N m; zeros for free joints).
    """
    robot = mb.robot
    q, v, p, u = _impact_geometry(robot, spec, case)
    P = spec.force * spec.duration * u
    if controller.startswith("ic2"):
        # Every IC2 law reduces to eq. (52)-(53) at the impulse level (frozen configuration, at rest).
        dtau = np.array(mb.ic2(q, p, P)).ravel()
        modes = "actuated"
    else:
        dtau = np.zeros(len(robot.actuated))
        modes = "free"
    res = mb.impact(spec.link, modes)(q=q, v=v, p=p, P=P, dtau=dtau)
    return {"N_local": np.array(res["N_local"]) / spec.duration, "omega": np.array(res["omega"]).ravel(),
            "tau": dtau / spec.duration}


def _simulate(robot: Robot, spec: ImpactSpec, case: ImpactCase) -> dict:
    """Time-domain runs of one case under every controller of the figure (planner.simulation).

    Returns controller name -> SimulationResult. The pulse is rectangular,
    its direction fixed in space at its start.
    """
    q, v, _, _ = _impact_geometry(robot, spec, case)
    pulse = ForcePulse(link=spec.link, s=case.point, magnitude=spec.force, duration=spec.duration, t0=spec.start,
                       angle=case.angle, shape="rect", frame="space")
    sc = Scenario(q0=list(q), v0=list(v), t_end=spec.t_end, impact=pulse, dt_out=spec.output_step)
    runs = dict(zip(spec.controllers, simulate_many(robot, sc, list(spec.controllers)).values()))
    for name, res in runs.items():
        if not res.success:
            raise FigureError(f"simulation of case {case.label!r} under {name} failed: {res.message}")
    return runs


@dataclass
class CaseResult:
    """Impulse-model and (when available) time-domain results of one case and controller."""

    case: ImpactCase
    controller: str
    impulse: dict
    sim: object
    """The SimulationResult of planner.simulation."""

    def window(self, spec: ImpactSpec) -> np.ndarray:
        """Samples inside the pulse (the simulation's impact phase), as a boolean mask."""
        return np.array([p is Phase.IMPACT for p in self.phases()])

    def phases(self) -> list[Phase]:
        """The phase of every sample."""
        return [Phase(p) for p in self.sim.phase]

    def reaction(self, j: int) -> np.ndarray:
        """Local reaction force at joint j over time, 2 x N, N."""
        return np.asarray(self.sim.N_local)[:, j - 1, :]

    def peak_impact(self, spec: ImpactSpec, j: int) -> float:
        """Largest |N_j| during the pulse, N (from the plotted samples)."""
        return float(np.max(np.linalg.norm(self.reaction(j)[:, self.window(spec)], axis=0)))

    def mean_impact(self, spec: ImpactSpec, j: int) -> float:
        """|reaction impulse over the pulse| / duration, N (the simulation's own window integral)."""
        return float(self.sim.metrics.reaction_impulse_magnitude_Ns[j - 1]) / spec.duration


def _impact_figure(pf: ProblemFile, out: Path, fid: str) -> tuple[Artifact, ImpactSpec, list[CaseResult]]:
    """Run every case of an impact figure; write the impulse-level CSV shared by Figs. 10-12."""
    spec = _impact_spec(pf, fid)
    robot = pf.robot
    mb = Multibody(robot)
    art = Artifact(fid, str(pf.path))
    results: list[CaseResult] = []
    rows = []
    for case in spec.cases:
        sims = _simulate(robot, spec, case)
        for ctrl in spec.controllers:
            imp = _impulse_case(mb, spec, case, ctrl)
            results.append(CaseResult(case, ctrl, imp, sims[ctrl]))
            row = [case.label, case.point, math.degrees(case.angle), ctrl]
            for j in spec.reaction_joints:
                nx, ny = imp["N_local"][:, j - 1]
                row += [nx, ny, math.hypot(nx, ny), imp["omega"][j - 1]]
            row += list(imp["tau"])
            rows.append(row)
    header = ["case", "point_m", "angle_deg", "controller"]
    for j in spec.reaction_joints:
        nm = robot.joint_names[j - 1]
        header += [f"reaction_{nm}_local_x_mean_N", f"reaction_{nm}_local_y_mean_N", f"reaction_{nm}_mean_norm_N",
                   f"omega_tilde_{nm}"]
    header += [f"tau_{a.name}_mean_{a.unit}" for a in robot.actuators]
    art.files.append(_write_csv(out / f"{fid}_impulse.csv", header, rows))
    return art, spec, results


def _sweep_value(spec: ImpactSpec, case: ImpactCase) -> float:
    return math.degrees(case.angle) if spec.sweep == "angle" else case.point


def _time_series_csv(path: Path, spec: ImpactSpec, results: list[CaseResult], joints, robot: Robot,
                     torques: bool) -> Path:
    """Long-format time series: one row per case, controller and sample."""
    header = ["case", "point_m", "angle_deg", "controller", "t_s", "phase"]
    for j in joints:
        nm = robot.joint_names[j - 1]
        header += [f"reaction_{nm}_local_x_N", f"reaction_{nm}_local_y_N", f"reaction_{nm}_norm_N"]
    if torques:
        header += [f"tau_{a.key}" for a in robot.actuators]
    rows = []
    for r in results:
        t = np.asarray(r.sim.t)
        cols = [t, [p.value for p in r.phases()]]
        for j in joints:
            n = r.reaction(j)
            cols += [n[0], n[1], np.linalg.norm(n, axis=0)]
        if torques:
            cols += list(np.asarray(r.sim.tau).reshape(len(robot.actuated), -1))
        for k in range(len(t)):
            rows.append([r.case.label, r.case.point, math.degrees(r.case.angle), r.controller]
                        + [float(cols[0][k]), cols[1][k]] + [float(c[k]) for c in cols[2:]])
    return _write_csv(path, header, rows)


def _reaction_sweep(pf: ProblemFile, out: Path, fid: str, title: str) -> Artifact:
    """Figs. 10a-c: local reaction force at one joint over time, one curve per swept impact parameter."""
    art, spec, results = _impact_figure(pf, out, fid)
    j = spec.reaction_joints[0]
    xs = np.array([_sweep_value(spec, r.case) for r in results])
    imp = np.array([math.hypot(*r.impulse["N_local"][:, j - 1]) for r in results])
    order = np.argsort(xs, kind="stable")
    unit = "deg" if spec.sweep == "angle" else "m"
    xlabel = "impact angle (deg)" if spec.sweep == "angle" else f"impact point on link {spec.link} (m)"
    art.files.append(_time_series_csv(out / f"{fid}.csv", spec, results, [j], pf.robot, torques=False))
    peak = np.array([r.peak_impact(spec, j) for r in results])
    mean = np.array([r.mean_impact(spec, j) for r in results])
    jn = pf.robot.joint_names[j - 1]
    art.files.append(_write_csv(out / f"{fid}_summary.csv",
                                ["case", "point_m", "angle_deg", f"reaction_{jn}_peak_impact_N",
                                 f"reaction_{jn}_mean_impact_N", f"reaction_{jn}_impulse_model_mean_N"],
                                [[r.case.label, r.case.point, math.degrees(r.case.angle), pk, mn, im]
                                 for r, pk, mn, im in zip(results, peak, mean, imp)]))
    f, axes = plt.subplots(1, 3, figsize=(15, 4.3))
    cmap = plt.get_cmap("viridis")
    for n, i in enumerate(order):
        r = results[i]
        t = np.asarray(r.sim.t)
        nl = r.reaction(j)
        style = dict(color="C3", lw=2.2) if r.case.at_cop and spec.sweep == "point" else \
            dict(color=cmap(n / max(len(order) - 1, 1)), lw=1.2)
        axes[0].plot(t, nl[0], label=r.case.label, **style)
        axes[1].plot(t, nl[1], label=r.case.label, **style)
    for ax, comp in zip(axes[:2], ("x (along link)", "y (normal)")):
        ax.axvspan(spec.start, spec.start + spec.duration, color="0.9")
        ax.set(xlabel="t (s)", ylabel=f"{jn} reaction, local {comp} (N)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=2)
    axes[2].plot(xs[order], peak[order], "ko-", label="peak during pulse (simulation)")
    axes[2].plot(xs[order], mean[order], "s--", color="C0", label="pulse mean (simulation)")
    axes[2].plot(xs[order], imp[order], "x:", color="C1", label="pulse mean (impulse model)")
    axes[2].set(xlabel=xlabel, ylabel=f"|{jn} reaction| (N)")
    axes[2].legend(fontsize=8)
    axes[2].grid(alpha=0.3)
    joints = "free joints" if spec.controllers[0] == "free" else spec.controllers[0]
    f.suptitle(f"{title}: {joints}, {spec.force:g} N for {spec.duration:g} s")
    metric = peak
    art.files.append(_save(f, out / f"{fid}.png"))
    i = int(np.argmin(metric))
    art.values.update({f"argmin_{'angle_deg' if spec.sweep == 'angle' else 'point_m'}": float(xs[i]),
                       f"reaction_{jn}_peak_impact_min_N": float(metric[i]),
                       f"reaction_{jn}_peak_impact_max_N": float(metric.max()),
                       f"reaction_{jn}_impulse_model_mean_max_N": float(imp.max()),
                       f"reaction_{jn}_impulse_model_mean_min_N": float(imp.min())})
    art.key[f"argmin peak |{jn} reaction|"] = f"{xs[i]:.4g} {unit} ({metric[i]:.3g} N vs max {metric.max():.4g} N)"
    art.key[f"impulse model |{jn} reaction|"] = f"{imp.min():.2g} .. {imp.max():.4g} N"
    return art


def fig10a(pf: ProblemFile, out: Path) -> Artifact:
    """Fig. 10a: joint-2 reaction for impact points along link 2 (free joints)."""
    return _reaction_sweep(pf, out, "fig10a", "Fig. 10a: joint-2 reaction vs impact point")


def fig10b(pf: ProblemFile, out: Path) -> Artifact:
    """Fig. 10b: joint-2 reaction for impact angles at link 2's CoP (free joints)."""
    return _reaction_sweep(pf, out, "fig10b", "Fig. 10b: joint-2 reaction vs impact angle at the CoP")


def fig10c(pf: ProblemFile, out: Path) -> Artifact:
    """Fig. 10c: joint-1 reaction for impact angles, joint 2 at link 1's CoP (free joints)."""
    return _reaction_sweep(pf, out, "fig10c", "Fig. 10c: joint-1 reaction vs impact angle, joint 2 at CoP 1")


def fig11(pf: ProblemFile, out: Path) -> Artifact:
    """Fig. 11: free joints against IC2, reactions at joints 1-2 (a) and IC2 motor/wheel torques (b)."""
    art, spec, results = _impact_figure(pf, out, "fig11")
    robot = pf.robot
    by_ctrl = {r.controller: r for r in results}
    art.files.append(_time_series_csv(out / "fig11a.csv", spec, results, spec.reaction_joints, robot, torques=False))
    ic2 = [r for r in results if r.controller.startswith("ic2")][:1]  # 11b shows the first IC2 law listed
    if ic2:
        art.files.append(_time_series_csv(out / "fig11b.csv", spec, ic2, [], robot, torques=True))
    nj = len(spec.reaction_joints)
    f, axes = plt.subplots(nj, 2, figsize=(11, 3.2 * nj), squeeze=False)
    for row, j in enumerate(spec.reaction_joints):
        for col, comp in enumerate(("x", "y")):
            ax = axes[row, col]
            for r in results:
                ax.plot(np.asarray(r.sim.t), r.reaction(j)[col], label=r.controller,
                        lw=1.6 if r.controller.startswith("ic2") else 1.1)
            ax.axvspan(spec.start, spec.start + spec.duration, color="0.9")
            ax.set(xlabel="t (s)", ylabel=f"{robot.joint_names[j - 1]} reaction, local {comp} (N)")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
    f.suptitle(f"Fig. 11a: joint reactions, {spec.force:g} N for {spec.duration:g} s at {spec.cases[0].point:g} m "
               f"on link {spec.link}")
    art.files.append(_save(f, out / "fig11a.png"))
    if ic2:
        f, ax = plt.subplots(figsize=(7, 4.2))
        tau = np.asarray(ic2[0].sim.tau).reshape(len(robot.actuated), -1)
        # During the pulse the wheel and every joint carry the same torque (eq. 53): dashes keep all visible.
        for i, name in enumerate(robot.actuator_names):
            ax.plot(np.asarray(ic2[0].sim.t), tau[i], label=name, lw=3.5 - 1.2 * i,
                    ls=("-", "--", ":", "-.")[i % 4])
        ax.axvspan(spec.start, spec.start + spec.duration, color="0.9")
        ax.set(xlabel="t (s)", ylabel="torque (N m)", title="Fig. 11b: IC2 joint motor and reaction-wheel torques")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        art.files.append(_save(f, out / "fig11b.png"))
    rows = []
    for j in spec.reaction_joints:
        jn = robot.joint_names[j - 1]
        row = [jn]
        for ctrl in spec.controllers:
            r = by_ctrl[ctrl]
            pk, mn = r.peak_impact(spec, j), r.mean_impact(spec, j)
            post = float(r.sim.metrics.peak("post_impact")[j - 1])
            # After the pulse the reactions depend on the controller's post-impact mode: CSV only.
            art.values.update({f"{ctrl}_reaction_{jn}_peak_impact_N": pk, f"{ctrl}_reaction_{jn}_mean_impact_N": mn})
            row += [pk, mn, post]
        rows.append(row)
        for ctrl in spec.controllers:
            if "free" in by_ctrl and ctrl.startswith("ic2"):
                fr = art.values[f"free_reaction_{jn}_peak_impact_N"]
                ic = art.values[f"{ctrl}_reaction_{jn}_peak_impact_N"]
                art.values[f"{ctrl}_reduction_{jn}"] = 1.0 - ic / fr
                art.key[f"peak |{jn} reaction| in pulse free -> {ctrl}"] = \
                    f"{fr:.4g} -> {ic:.3g} N ({100 * (1 - ic / fr):.1f}% less)"
    header = ["joint"] + [f"{c}_{m}_N" for c in spec.controllers
                          for m in ("reaction_peak_impact", "reaction_mean_impact", "reaction_peak_post_impact")]
    art.files.append(_write_csv(out / "fig11_summary.csv", header, rows))
    return art


def fig12(pf: ProblemFile, out: Path) -> Artifact:
    """Fig. 12: IC2 joint and wheel torques for various impact points on link 2."""
    art, spec, results = _impact_figure(pf, out, "fig12")
    robot = pf.robot
    law = next(c for c in spec.controllers if c.startswith("ic2"))
    ic2 = sorted([r for r in results if r.controller == law], key=lambda r: r.case.point)
    xs = np.array([r.case.point for r in ic2])
    imp_tau = np.array([r.impulse["tau"] for r in ic2])
    lcop = robot.links[spec.link - 1].l_cop
    jcol = robot.actuated.index(2 + spec.link)
    art.files.append(_time_series_csv(out / "fig12.csv", spec, ic2, [], robot, torques=True))
    mean_tau = np.array([_time_mean(r.sim.t, np.asarray(r.sim.tau).reshape(len(robot.actuated), -1), r.window(spec))
                         for r in ic2])
    art.files.append(_write_csv(out / "fig12_summary.csv",
                                ["case", "point_m"]
                                + [f"tau_{a.name}_mean_impact_{a.unit}" for a in robot.actuators]
                                + [f"tau_{a.name}_impulse_model_{a.unit}" for a in robot.actuators],
                                [[r.case.label, r.case.point] + list(m) + list(im)
                                 for r, m, im in zip(ic2, mean_tau, imp_tau)]))
    f, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.3))
    cmap = plt.get_cmap("coolwarm")
    for n, r in enumerate(ic2):
        tau = np.asarray(r.sim.tau).reshape(len(robot.actuated), -1)
        a1.plot(np.asarray(r.sim.t), tau[jcol], color="k" if r.case.at_cop else cmap(n / max(len(ic2) - 1, 1)),
                lw=2 if r.case.at_cop else 1.2, label=r.case.label)
    a1.axvspan(spec.start, spec.start + spec.duration, color="0.93")
    a1.set(xlabel="t (s)", ylabel=f"joint-{spec.link} torque (N m)",
           title=f"IC2 joint-{spec.link} torque over time (inboard joints and wheel: same in the pulse)")
    a1.legend(fontsize=7, ncol=2)
    a1.grid(alpha=0.3)
    for i, name in enumerate(robot.actuator_names):
        a2.plot(xs, mean_tau[:, i], ("o-", "s--", "^:", "d-.")[i % 4], ms=7 - 1.5 * i,
                label=f"{name} (simulation)")
    a2.plot(xs, imp_tau[:, jcol], "kx:", label="eq. 52 impulse model")
    a2.axvline(lcop, color="k", ls=":", lw=1)
    a2.axhline(0, color="k", lw=0.5)
    a2.set(xlabel=f"impact point on link {spec.link} (m)", ylabel="mean torque during the pulse (N m)",
           title=f"mean over the pulse; CoP at {lcop:.4f} m")
    a2.legend(fontsize=7)
    a2.grid(alpha=0.3)
    f.suptitle("Fig. 12: IC2 joint motor and reaction-wheel torques for various impact points")
    t = mean_tau[:, jcol]
    art.files.append(_save(f, out / "fig12.png"))
    cross = _zero_crossings(xs, t)
    jn = robot.joint_names[spec.link - 1]
    if cross:
        art.values[f"tau_{jn}_zero_crossing_m"] = cross[0]
        art.key[f"joint-{spec.link} torque sign change"] = f"{cross[0]:.4f} m (CoP {lcop:.4f} m)"
    at = [i for i, r in enumerate(ic2) if r.case.at_cop]
    if at:
        art.values[f"tau_{jn}_at_cop_Nm"] = float(t[at[0]])
        art.values[f"tau_{jn}_max_abs_Nm"] = float(np.max(np.abs(t)))
        art.key["torque at CoP / max"] = f"{t[at[0]]:.3g} / {np.max(np.abs(t)):.4g} N m"
    return art


def _time_mean(t, y, mask) -> np.ndarray:
    """Time average (trapezoidal) of each row of y over the samples in mask."""
    t = np.asarray(t)[mask]
    return np.trapezoid(np.asarray(y)[:, mask], t, axis=1) / (t[-1] - t[0])


def _zero_crossings(x, y) -> list[float]:
    """Abscissae where the piecewise-linear y(x) changes sign (a sample exactly at zero counts once)."""
    out = []
    for i in range(len(x) - 1):
        if y[i] == 0.0 and (i == 0 or y[i - 1] != 0.0):
            out.append(float(x[i]))
        elif y[i] * y[i + 1] < 0:
            out.append(float(x[i] - y[i] * (x[i + 1] - x[i]) / (y[i + 1] - y[i])))
    return out


GENERATORS: dict[str, Callable[[ProblemFile, Path], Artifact]] = {
    "table1": table1, "fig4": fig4, "fig5": fig5, "fig6": fig6, "fig10a": fig10a, "fig10b": fig10b,
    "fig10c": fig10c, "fig11": fig11, "fig12": fig12,
}
"""Figure id -> generator; the problem file's ``figure.id`` picks one."""


def write_values(path: Path, artifacts: list[Artifact]) -> Path:
    """Write the key numbers of ``artifacts`` as CSV rows: figure, key (with its unit suffix), value."""
    rows = [[a.name, k, float(v)] for a in artifacts for k, v in a.values.items()]
    return _write_csv(Path(path), ["figure", "key", "value"], rows)


def figure_id(pf: ProblemFile) -> str:
    """The ``figure.id`` of a problem file (validated)."""
    fig = pf.section("figure")
    if fig is None:
        raise ConfigError(str(pf.path), "figure", "a figure section",
                          raw="expected a figure section (id and its keys), got nothing (missing required section)")
    fig.mapping()
    return Node(fig.value.get("id"), fig.source, "figure.id").string(FIGURE_IDS)


def generate(pf: ProblemFile, out: Path) -> Artifact:
    """Run the generator named by the file's ``figure.id`` into directory ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    return GENERATORS[figure_id(pf)](pf, out)


#: Where the figure files live beside the source (a checkout; they are not installed).
SOURCE_PROBLEMS = Path(__file__).resolve().parents[1] / "problems" / "paper"


def default_problems() -> Path:
    """``problems/paper`` of the current directory when there is one, else that of the source tree."""
    here = Path("problems") / "paper"
    return here if here.is_dir() else SOURCE_PROBLEMS


def problem_files(directory: Path, option: str = "--problems") -> dict[str, ProblemFile]:
    """Figure id -> problem file, for every ``*.yaml`` of ``directory`` (one file per id)."""
    if not directory.is_dir():
        raise ConfigError("<command line>", option, "a directory of figure problem files",
                          raw=f"expected a directory of figure problem files, got {excerpt(str(directory))} "
                              "(no such directory)")
    found: dict[str, ProblemFile] = {}
    for path in sorted(directory.glob("*.yaml")):
        pf = ProblemFile(path)
        fid = figure_id(pf)
        if fid in found:
            raise ConfigError(str(path), "figure.id", f"an id not used by another file ({found[fid].path.name})", fid)
        found[fid] = pf
    return found


class ReproduceResult(OptimizeResult):
    """The figures ``preimpact reproduce`` made.

    Attributes
    ----------
    status : Status
        ``success`` (a figure that cannot be made raises).
    message : str
    timings : dict
        ``<figure id>_s`` per figure and ``total_s``, s.
    out : Path
        The output directory.
    artifacts : list of Artifact
        Per figure: its files, printed key figures and key numbers.
    """

    def to_dict(self) -> dict:
        """The JSON of ``preimpact reproduce --json`` (README "Outputs / reproduce")."""
        return {**header("reproduce"), "status": Status(self.status).value, "message": self.message,
                "timings": dict(self.timings), "out": str(self.out),
                "figures": [{"id": a.name, "source": a.source, "files": [str(f) for f in a.files],
                             "values": dict(a.values)} for a in self.artifacts]}


def reproduce(out: str | Path, only: list[str] | None = None, problems: str | Path | None = None,
              progress: Callable[[str], None] | None = None) -> ReproduceResult:
    """Regenerate the paper's figures named by ``only`` (default all) from the figure files of
    ``problems`` (default :func:`default_problems`) into ``out``.

    Raises
    ------
    ConfigError
        An unknown id, a missing directory or figure file, two files with one id, an invalid key.
    """
    wanted = list(FIGURE_IDS) if only is None else list(only)
    bad = [w for w in wanted if w not in FIGURE_IDS]
    if bad or not wanted:
        raise ConfigError("<command line>", "--only", "comma-separated ids from " + ", ".join(FIGURE_IDS),
                          ",".join(wanted))
    directory = Path(problems) if problems is not None else default_problems()
    files = problem_files(directory)
    missing = [w for w in wanted if w not in files]
    if missing:
        raise ConfigError(str(directory), "--only", "figures that have a problem file here", ", ".join(missing))
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError("<command line>", "--out", "a writable directory",
                          raw=f"cannot create {out} ({exc.strerror})") from None
    t_all = time.perf_counter()
    artifacts, timings = [], {}
    for i, fid in enumerate(wanted):
        if progress is not None and len(wanted) > 1:
            progress(f"reproduce: {fid} ({i + 1} of {len(wanted)})")
        t0 = time.perf_counter()
        artifacts.append(generate(files[fid], out))
        timings[f"{fid}_s"] = time.perf_counter() - t0
    timings["total_s"] = time.perf_counter() - t_all
    return ReproduceResult(status=Status.SUCCESS, message=f"{len(artifacts)} figures written to {out}",
                           timings=timings, out=out, artifacts=artifacts)
