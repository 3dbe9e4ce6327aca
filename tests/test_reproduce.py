"""``preimpact reproduce``: the paper's Table 1 and figures, checked from the CSVs they write.

Each figure's physics fact is asserted against numbers computed here
independently (eq. 7 written out, eq. 12 from the YAML data, finite
differences), never against the generator's own helpers.
"""

from __future__ import annotations

import csv
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from planner.cli import main

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "problems" / "paper"
L_COP_2 = 0.3 + 2.5 / (20 * 0.3)  # 0.71667 m, link 2 of Table 1 (eq. 12 by hand)
L_COP_1 = 0.3 + 3.33 / (30 * 0.3)  # 0.67 m


def eq7(c_id, phi):
    """Eq. (7) as printed: Omega~^2 = 1 + (C_ID^2 - 2 C_ID) sin^2 phi."""
    return np.sqrt(np.maximum(1.0 + (np.asarray(c_id) ** 2 - 2 * np.asarray(c_id)) * np.sin(phi) ** 2, 0.0))


def read_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


def column(path: Path, name: str, where=None) -> np.ndarray:
    header, rows = read_csv(path)
    i = header.index(name)
    return np.array([float(r[i]) for r in rows if where is None or where(dict(zip(header, r)))])


def assert_png(path: Path) -> None:
    import matplotlib.image as mpimg

    assert path.stat().st_size > 10_000, f"{path.name} is suspiciously small"
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 300
    assert float(np.std(img[..., :3])) > 0.02, f"{path.name} is blank"


@pytest.fixture(scope="module")
def closed_form(tmp_path_factory):
    out = tmp_path_factory.mktemp("closed")
    assert main(["reproduce", "--out", str(out), "--only", "table1,fig4,fig5,fig6", "--values",
                 str(out / "values.csv")]) == 0
    return out


# ----------------------------------------------------------------------------- Table 1
def test_table1_cops(closed_form):
    csvp = closed_form / "table1.csv"
    lcop = column(csvp, "l_cop_m")
    printed = column(csvp, "l_cop_printed_m")
    robot = yaml.safe_load((ROOT / "problems" / "table1_planar.yaml").read_text())["robot"]
    by_hand = [l["cm"] + l["inertia"] / (l["mass"] * l["cm"]) for l in robot["links"]]
    np.testing.assert_allclose(lcop, by_hand, rtol=0, atol=1e-12)
    np.testing.assert_allclose(lcop, [0.67, 0.716666666667], atol=1e-9)
    # Table 1 prints the CoPs rounded to two decimals.
    assert [round(x, 2) for x in lcop] == list(printed)
    cmd = column(csvp, "c_md")
    np.testing.assert_allclose(cmd, [3.33 / (3.33 + 30 * 0.09), 2.5 / (2.5 + 20 * 0.09)], atol=1e-12)
    assert_png(closed_form / "table1.png")


# ----------------------------------------------------------------------------- Fig. 4
def test_fig4_sensitivities_match_finite_differences(closed_form):
    header, rows = read_csv(closed_form / "fig4a.csv")
    assert header == ["c_id", "phi_deg", "d_omega_d_phi_per_rad"]          # long format: one row per sample
    data = np.array([[float(x) for x in r] for r in rows])
    h = 1e-6
    peaks = {}
    for c in sorted(set(data[:, 0])):
        curve = data[data[:, 0] == c]
        phi, slope = np.radians(curve[:, 1]), curve[:, 2]
        fd = (eq7(c, phi + h) - eq7(c, phi - h)) / (2 * h)
        ok = ~np.isnan(slope) & (np.abs(phi - math.pi / 2) > 1e-3)  # the cone point has no derivative
        assert ok.sum() >= phi.size - 1, c             # NaNs only at the cone point, so the check below bites
        np.testing.assert_allclose(slope[ok], fd[ok], atol=1e-6)
        peaks[c] = np.nanmax(np.abs(slope))
    # Section 3.1: the angle sensitivity is largest for an impact at the CoP.
    assert max(peaks, key=peaks.get) == 1.0
    header, rows = read_csv(closed_form / "fig4b.csv")
    assert header == ["phi_deg", "c_id", "d_omega_d_c_id"]
    data = np.array([[float(x) for x in r] for r in rows])
    for p_deg in sorted(set(data[:, 0])):
        curve = data[data[:, 0] == p_deg]
        p, cid, slope = math.radians(p_deg), curve[:, 1], curve[:, 2]
        fd = (eq7(cid + h, p) - eq7(cid - h, p)) / (2 * h)
        ok = np.abs(cid - 1.0) > 1e-3
        np.testing.assert_allclose(slope[ok], fd[ok], atol=1e-6)
        if abs(p - math.pi / 2) < 1e-12:
            # ... and at phi = 90 deg the C_ID sensitivity has the constant magnitude 1.
            np.testing.assert_allclose(np.abs(slope[ok]), 1.0, atol=1e-12)
    assert_png(closed_form / "fig4.png")


# ----------------------------------------------------------------------------- Fig. 5
def test_fig5_region_boundary_is_eq7_at_the_bound(closed_form):
    csvp = closed_form / "fig5.csv"
    phi = np.radians(column(csvp, "phi_deg"))
    lo, hi = column(csvp, "c_id_lower"), column(csvp, "c_id_upper")
    inner = slice(1, -1)  # the end points sit on phi_min, where the root is taken at zero
    np.testing.assert_allclose(eq7(lo[inner], phi[inner]), 0.4, atol=1e-9)
    np.testing.assert_allclose(eq7(hi[inner], phi[inner]), 0.4, atol=1e-9)
    assert math.degrees(phi[0]) == pytest.approx(66.42, abs=0.005)  # eq. 37
    assert math.degrees(phi[0]) == pytest.approx(math.degrees(math.asin(math.sqrt(1 - 0.16))), abs=1e-9)
    mid = int(np.argmin(np.abs(phi - math.pi / 2)))
    assert (lo[mid], hi[mid]) == pytest.approx((0.6, 1.4), abs=1e-9)  # eq. 38
    assert_png(closed_form / "fig5.png")


# ----------------------------------------------------------------------------- Fig. 6
def test_fig6_points_b_c_at_eq7_not_the_misprint(closed_form):
    header, rows = read_csv(closed_form / "fig6_points.csv")
    pts = {r[0]: dict(zip(header, r)) for r in rows}
    b, c = float(pts["B"]["c_id"]), float(pts["C"]["c_id"])
    assert (b, c) == pytest.approx((0.7793, 1.2207), abs=5e-5)
    assert eq7(b, math.radians(70)) == pytest.approx(0.4, abs=1e-12)
    assert eq7(c, math.radians(70)) == pytest.approx(0.4, abs=1e-12)
    # The text of Section 3.3 reads 0.68 / 1.32: that belongs to phi = 75.3 deg, not 70.
    assert abs(b - 0.68) > 0.09 and abs(c - 1.32) > 0.09
    assert eq7(0.68, math.radians(75.3)) == pytest.approx(0.4, abs=2e-3)
    assert float(pts["A"]["c_id"]) == pytest.approx(0.6, abs=1e-12)     # eq. (38): 1 -/+ 0.4
    assert float(pts["D"]["c_id"]) == pytest.approx(1.4, abs=1e-12)
    # eq. (40) turns C_ID into an impact point on link 2: l = l_cop + r_cop (C_ID - 1) / C_MD.
    cmd2, rcop2 = 2.5 / (2.5 + 1.8), 2.5 / 6.0
    assert float(pts["B"]["point_along_link_m"]) == pytest.approx(L_COP_2 + rcop2 * (b - 1) / cmd2, abs=1e-12)
    # The curves are eq. (7).
    header, rows = read_csv(closed_form / "fig6.csv")
    assert header == ["phi_deg", "c_id", "omega_tilde"]
    data = np.array([[float(x) for x in r] for r in rows])
    assert len(set(data[:, 0])) == 6                                      # one curve per phi_deg of fig6.yaml
    np.testing.assert_allclose(data[:, 2], eq7(data[:, 1], np.radians(data[:, 0])), atol=1e-9)
    assert_png(closed_form / "fig6.png")


# ----------------------------------------------------------------------------- bad input
def _figure_with(tmp_path: Path, edit, fid: str = "fig10a") -> Path:
    """A problem directory holding one edited copy of problems/paper/<fid>.yaml (robot file alongside)."""
    d = tmp_path / "paper"
    d.mkdir()
    shutil.copy(ROOT / "problems" / "table1_planar.yaml", tmp_path / "table1_planar.yaml")
    data = yaml.safe_load((PAPER / f"{fid}.yaml").read_text())
    edit(data)
    (d / f"{fid}.yaml").write_text(yaml.safe_dump(data))
    return d


_fig10a_with = _figure_with


def _set(path, value):
    def edit(data):
        node = data
        for k in path[:-1]:
            node = node[k]
        if value is _DELETE:
            del node[path[-1]]
        else:
            node[path[-1]] = value
    return edit


_DELETE = object()


@pytest.mark.parametrize("edit, match", [
    (_set(["figure", "colour"], "red"), r"figure\.colour: expected one of the known keys.*got unknown key"),
    (_set(["figure", "sweep", "point"], [0.5, 1.5]), r"figure\.sweep\.point\[1\]: expected a point on the link"),
    (_set(["figure", "impact", "point"], 0.5), r"figure\.impact\.point: expected no point \(figure\.sweep\.point "
                                              r"gives its values\)"),
    (_set(["figure", "sweep", "angle_deg"], [60, 90]), r"figure\.sweep: expected one key, point or angle_deg"),
    (_set(["figure", "impact", "angle_deg"], [60, 90]),
     r"figure\.impact\.angle_deg: expected one value \(a list of values to sweep goes under figure\.sweep\.angle_deg\)"),
    (_set(["figure", "impact", "angle_deg"], 0), r"figure\.impact\.angle_deg: expected an impact angle in \(0, 180\)"),
    (_set(["figure", "impact", "force_N"], -5), r"figure\.impact\.force_N: expected a number in \[1e-09, 1e\+07\] N, "
                                               r"got -5"),
    (_set(["figure", "impact", "link"], 1), r"figure\.impact\.link: expected the last link \(2\)"),
    (_set(["figure", "impact", "duration_s"], _DELETE),
     r"figure\.impact\.duration_s: expected the pulse duration, s, got nothing \(missing required key\)"),
    (_set(["figure", "controllers"], ["free", "pid"]), r"figure\.controllers\[1\]: expected one of free, ic2"),
    (_set(["figure", "controllers"], ["free", "ic2"]), r"figure\.controllers: expected a single controller"),
    (_set(["figure", "reaction_joints"], [3]), r"figure\.reaction_joints\[0\]: expected an integer <= 2"),
    (_set(["figure", "reaction_joints"], ["elbow"]),
     r"figure\.reaction_joints\[0\]: expected a joint name \(joint1, joint2\)"),
    (_set(["figure", "t_end_s"], 0.005), r"figure\.t_end_s: expected a time after the pulse ends"),
    (_set(["figure", "output_step_s"], 0.01), r"figure\.output_step_s: expected a step at most a fifth"),
    (_set(["state", "q_deg"], [90]), r"state\.q_deg: expected a list of 2 finite numbers in deg"),
    (_set(["state"], _DELETE), r"state: expected a state section \(q_deg"),
    (_set(["figure", "id"], "fig99"), r"figure\.id: expected one of table1, fig4"),
    (_set(["figure"], _DELETE), r"figure: expected a figure section \(id and its keys\), got nothing"),
    (_set(["figures"], {}), r"figures: expected a known section"),
    # keys of earlier versions name their replacement
    (_set(["figure", "step"], 1e-4), r"figure\.step: .*use figure\.output_step_s"),
    (_set(["figure", "t_end"], 0.03), r"figure\.t_end: .*use figure\.t_end_s"),
    (_set(["figure", "q_deg"], [-90, 90]), r"figure\.q_deg: .*use state\.q_deg"),
    (_set(["figure", "impact", "force"], 1000), r"figure\.impact\.force: .*use figure\.impact\.force_N"),
    (_set(["figure", "impact", "start"], 0.0), r"figure\.impact\.start: .*use figure\.impact\.start_s"),
])
def test_bad_problem_file_is_one_line_exit_2(tmp_path, capsys, edit, match):
    d = _fig10a_with(tmp_path, edit)
    code = main(["reproduce", "--out", str(tmp_path / "out"), "--problems", str(d), "--only", "fig10a"])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert "fig10a.yaml" in err
    assert __import__("re").search(match, err), err


def _offset_robot(data):
    """The figure's robot given inline, with link 2's CM 5 cm off its axis."""
    robot = yaml.safe_load((ROOT / "problems" / "table1_planar.yaml").read_text())["robot"]
    robot["links"][1]["cm_offset"] = 0.05
    data["robot"] = robot


@pytest.mark.parametrize("fid, edit, match", [
    ("fig10a", _set(["figure", "sweep", "point"], []),
     r"figure\.sweep\.point: expected a non-empty list of distances in m along the link, or cop"),
    ("fig10a", _set(["figure", "sweep", "point"], [0.5, "end"]),
     r"figure\.sweep\.point\[1\]: expected a distance in m from the link's joint, or cop"),
    ("fig10a", _set(["figure", "sweep", "point"], [0.0, 0.5]),
     r"figure\.sweep\.point\[0\]: expected a number in \[1e-09, 100\] m \(or cop\), got 0.0"),
    ("fig11", _set(["figure", "impact", "point"], "tip"),
     r"figure\.impact\.point: expected a distance in m from the link's joint, or cop"),
    ("fig10b", _set(["figure", "sweep", "angle_deg"], []),
     r"figure\.sweep\.angle_deg: expected a non-empty list of impact angles in deg"),
    ("fig10a", _set(["figure", "impact", "start_s"], -1),
     r"figure\.impact\.start_s: expected a number in \[0, 1e\+06\] s, got -1"),
    ("fig10a", _offset_robot, r"figure\.impact\.link: expected a link whose CM is on its axis"),
    ("fig10a", _set(["figure", "controllers"], []), r"figure\.controllers: expected a non-empty list of distinct controllers"),
    ("fig10a", _set(["figure", "controllers"], ["free", "free"]), r"figure\.controllers: expected a non-empty list of distinct"),
    ("fig10a", _set(["figure", "reaction_joints"], []), r"figure\.reaction_joints: expected a non-empty list of joint names"),
    ("fig12", _set(["figure", "controllers"], ["free"]), r"figure\.controllers: expected a list naming an IC2 controller"),
    ("fig5", _set(["figure", "omega_bound"], 1.5), r"figure\.omega_bound: expected a number in \[1e-09, 1\] \(Omega~ bound\), got 1.5"),
    ("fig5", _set(["figure", "samples"], 5), r"figure\.samples: expected an integer >= 11"),
    ("fig6", _set(["figure", "example_phi_deg"], 60),
     r"figure\.example_phi_deg: expected an angle of at least phi_min = 66\.42 deg for Omega~ = 0\.4"),  # eq. 37
    ("fig6", _set(["figure", "phi_deg"], []), r"figure\.phi_deg: expected a non-empty list of numbers in deg"),
    ("fig6", _set(["figure", "link"], 3), r"figure\.link: expected an integer <= 2"),
    ("fig4", _set(["figure", "c_id"], []), r"figure\.c_id: expected a non-empty list of numbers"),
    ("fig4", _set(["figure", "samples"], 200000), r"figure\.samples: expected an integer <= 100001"),
    ("table1", _set(["figure", "printed_cop_m"], [0.67]),
     r"figure\.printed_cop_m: expected a list of 2 finite numbers in m"),
    ("table1", _set(["figure", "printed_cop"], [0.67, 0.72]), r"figure\.printed_cop: .*use figure\.printed_cop_m"),
])
def test_bad_figure_rules_are_one_line_exit_2(tmp_path, capsys, fid, edit, match):
    d = _figure_with(tmp_path, edit, fid)
    code = main(["reproduce", "--out", str(tmp_path / "out"), "--problems", str(d), "--only", fid])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert f"{fid}.yaml: " in err
    assert __import__("re").search(match, err), err


@pytest.mark.parametrize("argv, match", [
    (["--only", "fig99"], r"--only: expected comma-separated ids from table1"),
    (["--only", ","], r"--only: expected comma-separated ids"),
    (["--problems", "/nonexistent/dir"], r"<command line>: --problems: expected a directory of figure problem files, got '/nonexistent/dir' "
                                       r"\(no such directory\)"),
])
def test_bad_command_line_is_one_line_exit_2(tmp_path, capsys, argv, match):
    code = main(["reproduce", "--out", str(tmp_path / "out")] + argv)
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert __import__("re").search(match, err), err


def test_duplicate_figure_ids_and_missing_figure_are_rejected(tmp_path, capsys):
    d = _fig10a_with(tmp_path, lambda data: None)
    shutil.copy(d / "fig10a.yaml", d / "copy.yaml")
    assert main(["reproduce", "--out", str(tmp_path / "o"), "--problems", str(d), "--only", "fig10a"]) == 2
    assert "figure.id: expected an id not used by another file" in capsys.readouterr().err
    (d / "copy.yaml").unlink()
    assert main(["reproduce", "--out", str(tmp_path / "o"), "--problems", str(d), "--only", "fig11"]) == 2
    assert "--only: expected figures that have a problem file here" in capsys.readouterr().err


# ----------------------------------------------------------------------------- Figs. 10-12 (time domain)
@pytest.fixture(scope="module")
def timed(tmp_path_factory):
    out = tmp_path_factory.mktemp("timed")
    assert main(["reproduce", "--out", str(out), "--only", "fig10a,fig10b,fig10c,fig11,fig12", "--values",
                 str(out / "values.csv")]) == 0
    return out


def _summary(path: Path) -> dict[str, dict[str, str]]:
    header, rows = read_csv(path)
    return {r[0]: dict(zip(header, r)) for r in rows}


def _window_peak(path: Path, case: str, j: int, controller: str | None = None) -> float:
    """max |N_j| over the pulse samples (phase impact) of one case, recomputed from the time-series CSV."""
    return float(np.max(column(path, f"reaction_joint{j}_norm_N",
                               where=lambda r: r["case"] == case and r["phase"] == "impact"
                               and (controller is None or r["controller"] == controller))))


@pytest.mark.slow
def test_fig10a_joint2_reaction_smallest_at_the_cop(timed):
    s = _summary(timed / "fig10a_summary.csv")
    pts = np.array([float(r["point_m"]) for r in s.values()])
    peak = np.array([float(r["reaction_joint2_peak_impact_N"]) for r in s.values()])
    grid_step = 0.1
    # The extra case at the CoP itself has the smallest peak of all (not merely one near it).
    assert abs(pts[np.argmin(peak)] - L_COP_2) <= 1e-12
    # Among the 0.1 m grid alone (without the extra CoP case) the minimum is the neighbour of the CoP.
    on_grid = np.abs(pts - L_COP_2) > 1e-9
    assert abs(pts[on_grid][np.argmin(peak[on_grid])] - L_COP_2) <= grid_step
    # "Almost eliminated": the time-domain peak at the CoP is under 1 % of the largest one.
    assert peak[~on_grid][0] < 0.01 * peak.max()
    # The plotted time series hold these peaks.
    for case, row in s.items():
        assert _window_peak(timed / "fig10a.csv", case, 2) == pytest.approx(float(row["reaction_joint2_peak_impact_N"]),
                                                                              rel=1e-12)
    # Independent cross-check: the pulse-mean reaction of the simulation is the exact impulse model's
    # reaction impulse / duration, up to the links' small rotation during 0.01 s.
    mean = np.array([float(r["reaction_joint2_mean_impact_N"]) for r in s.values()])
    imp = np.array([float(r["reaction_joint2_impulse_model_mean_N"]) for r in s.values()])
    big = imp > 50.0
    np.testing.assert_allclose(mean[big], imp[big], rtol=0.02)
    assert imp[~on_grid][0] < 1e-9 * imp.max()  # exactly zero at the CoP in the impulse model
    # Away from the CoP the reaction is mostly the normal component (local y), as the paper's plot shows.
    assert_png(timed / "fig10a.png")


def test_fig10b_joint2_reaction_smallest_for_a_normal_impact(timed):
    s = _summary(timed / "fig10b_summary.csv")
    ang = np.array([float(r["angle_deg"]) for r in s.values()])
    peak = np.array([float(r["reaction_joint2_peak_impact_N"]) for r in s.values()])
    assert ang[np.argmin(peak)] == 90.0
    assert np.sort(peak)[0] < 0.1 * np.sort(peak)[1]
    # Impulse model: at the CoP only the along-axis part F cos(phi) reaches joint 2, and the chain is
    # linear in it, so |N2| / |cos phi| is one constant and phi, 180 - phi give the same reaction.
    imp = _summary(timed / "fig10b_impulse.csv")
    a = np.radians([float(r["angle_deg"]) for r in imp.values()])
    n2 = np.array([float(r["reaction_joint2_mean_norm_N"]) for r in imp.values()])
    oblique = np.abs(np.cos(a)) > 1e-6
    ratio = n2[oblique] / np.abs(np.cos(a[oblique]))
    np.testing.assert_allclose(ratio, ratio[0], rtol=1e-9)
    assert n2[~oblique][0] < 1e-9 * n2.max()
    assert_png(timed / "fig10b.png")


def test_fig10c_joint1_reaction_smallest_at_90deg_with_joint2_at_cop1(timed, capsys):
    s = _summary(timed / "fig10c_summary.csv")
    ang = np.array([float(r["angle_deg"]) for r in s.values()])
    peak = np.array([float(r["reaction_joint1_peak_impact_N"]) for r in s.values()])
    assert ang[np.argmin(peak)] == 90.0
    assert peak.min() < 0.5 * np.sort(peak)[1]
    # With links normal and joint 2 on link 1's CoP, the impulse model filters every angle completely:
    # the along-axis part arrives at link 1 as a normal impact at its CoP, where joint 2 sits.
    imp = column(timed / "fig10c_impulse.csv", "reaction_joint1_mean_norm_N")
    assert imp.max() < 1e-9 * 1000.0
    # ... so what the simulation shows comes from the links turning during the pulse: small next to 1 kN.
    assert peak.max() < 0.01 * 1000.0
    assert_png(timed / "fig10c.png")


def test_fig11_ic2_cuts_the_reactions_during_the_impact(timed):
    s = _summary(timed / "fig11_summary.csv")
    for j in (1, 2):
        row = s[f"joint{j}"]
        free, ic2 = float(row["free_reaction_peak_impact_N"]), float(row["ic2_reaction_peak_impact_N"])
        assert ic2 < 0.25 * free, (j, free, ic2)
        assert _window_peak(timed / "fig11a.csv", "1 m", j, "free") == pytest.approx(free, rel=1e-12)
        assert _window_peak(timed / "fig11a.csv", "1 m", j, "ic2") == pytest.approx(ic2, rel=1e-12)
    # Free joints at the tip, 100 N: the pulse-mean reaction is the exact impulse model's within 5 %
    # (the pulse lasts 0.1 s, so the links turn more than in Fig. 10).
    imp = {r["controller"]: r for r in _summary_rows(timed / "fig11_impulse.csv")}
    assert float(s["joint2"]["free_reaction_mean_impact_N"]) == pytest.approx(
        float(imp["free"]["reaction_joint2_mean_norm_N"]), rel=0.05)
    # 11b: during the pulse the joint-2 torque is eq. (52), (l_cop - l) F, and the wheel and joint 1 apply
    # the same torque (eq. 53 and the remark after it).
    win = lambda r: r["phase"] == "impact"  # noqa: E731
    tau2 = column(timed / "fig11b.csv", "tau_joint2_Nm", where=win)
    assert tau2[0] == pytest.approx((L_COP_2 - 1.0) * 100.0, rel=1e-9)
    np.testing.assert_allclose(tau2, (L_COP_2 - 1.0) * 100.0, rtol=0.01)
    np.testing.assert_allclose(column(timed / "fig11b.csv", "tau_joint1_Nm", where=win), tau2, rtol=1e-9)
    np.testing.assert_allclose(column(timed / "fig11b.csv", "tau_wheel_Nm", where=win), tau2, rtol=1e-9)
    assert_png(timed / "fig11a.png")
    assert_png(timed / "fig11b.png")


def _summary_rows(path: Path) -> list[dict[str, str]]:
    header, rows = read_csv(path)
    return [dict(zip(header, r)) for r in rows]


def test_fig12_ic2_torque_changes_sign_at_the_cop(timed):
    rows = _summary_rows(timed / "fig12_summary.csv")
    x = np.array([float(r["point_m"]) for r in rows])
    tau = np.array([float(r["tau_joint2_mean_impact_Nm"]) for r in rows])
    beyond, inside = x > L_COP_2 + 1e-9, x < L_COP_2 - 1e-9
    assert np.all(tau[beyond] < 0) and np.all(tau[inside] > 0)  # clockwise beyond the CoP (Section 6.2)
    at = np.abs(x - L_COP_2) < 1e-9
    assert abs(tau[at][0]) < 0.01 * np.abs(tau).max()
    # Linear interpolation of the mean torque crosses zero within a grid step of the CoP.
    order = np.argsort(x)
    xs, ts = x[order][~at[order]], tau[order][~at[order]]
    i = int(np.flatnonzero(ts[:-1] * ts[1:] < 0)[0])
    zero = xs[i] - ts[i] * (xs[i + 1] - xs[i]) / (ts[i + 1] - ts[i])
    assert abs(zero - L_COP_2) < 0.1
    # The mean torque is eq. (52), (l_cop - l) F, up to the link's turn during the pulse.
    np.testing.assert_allclose(tau[~at], (L_COP_2 - x[~at]) * 100.0, rtol=0.02)
    assert_png(timed / "fig12.png")


def test_summary_table_names_every_figure_and_its_key_numbers(tmp_path, capsys):
    assert main(["reproduce", "--out", str(tmp_path), "--only", "table1,fig6,fig10b"]) == 0
    out = capsys.readouterr().out
    assert "0.7167 m (printed 0.72)" in out and "0.6700 m (printed 0.67)" in out
    assert "C_ID = 0.7793 / 1.2207" in out
    assert "argmin peak |joint2 reaction|: 90 deg" in out
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["table1.csv", "table1.png", "fig6.csv", "fig6_points.csv", "fig6.png", "fig10b.csv", "fig10b.png",
         "fig10b_summary.csv", "fig10b_impulse.csv"])


# ----------------------------------------------------------------------------- regression reference
def test_key_numbers_match_the_regression_reference(closed_form, timed):
    """Key numbers against tests/reference/reproduce_values.csv.

    Regenerate (after a deliberate change) with
    ``preimpact reproduce --out /tmp/paper --values tests/reference/reproduce_values.csv``.
    """
    ref = {(r[0], r[1]): float(r[2]) for r in read_csv(ROOT / "tests" / "reference" / "reproduce_values.csv")[1]}
    got = {}
    for d in (closed_form, timed):
        got.update({(r[0], r[1]): float(r[2]) for r in read_csv(d / "values.csv")[1]})
    assert set(got) == set(ref)
    for k, v in ref.items():
        # atol covers the round-off-level reactions (1e-14 N) of the exact CoP cases.
        assert got[k] == pytest.approx(v, rel=1e-6, abs=1e-6), k


def test_json_is_the_library_result(tmp_path, capsys):
    """``reproduce --json`` prints planner.paper.reproduce's document: the header, per figure its
    files and key numbers (those of ``--values``)."""
    assert main(["reproduce", "--out", str(tmp_path), "--only", "table1,fig5", "--json", "--values",
                 str(tmp_path / "v.csv")]) == 0
    doc = __import__("json").loads(capsys.readouterr().out)
    assert (doc["schema_version"], doc["kind"], doc["status"]) == (1, "reproduce", "success")
    figures = {f["id"]: f for f in doc["figures"]}
    assert set(doc["timings"]) == {"table1_s", "fig5_s", "total_s"} and list(figures) == ["table1", "fig5"]
    values = {(r[0], r[1]): float(r[2]) for r in read_csv(tmp_path / "v.csv")[1]}
    assert {(f, k): v for f, d in figures.items() for k, v in d["values"].items()} == values
    assert figures["table1"]["values"]["l_cop_link2_m"] == pytest.approx(L_COP_2, abs=1e-12)
    assert sorted(Path(f).name for f in figures["fig5"]["files"]) == ["fig5.csv", "fig5.png"]


def test_out_that_is_a_file_is_one_line_exit_2(tmp_path, capsys):
    target = tmp_path / "taken"
    target.write_text("x")
    assert main(["reproduce", "--out", str(target), "--only", "table1"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "--out: expected a directory" in err
