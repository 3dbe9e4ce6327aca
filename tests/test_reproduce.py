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
    assert main(["reproduce", "--out", str(out), "--only", "table1,fig4,fig5,fig6"]) == 0
    return out


# ----------------------------------------------------------------------------- Table 1
def test_table1_cops(closed_form):
    csvp = closed_form / "table1.csv"
    lcop = column(csvp, "l_cop [m]")
    printed = column(csvp, "l_cop_printed [m]")
    robot = yaml.safe_load((ROOT / "problems" / "table1_planar.yaml").read_text())["robot"]
    by_hand = [l["cm"] + l["inertia"] / (l["mass"] * l["cm"]) for l in robot["links"]]
    np.testing.assert_allclose(lcop, by_hand, rtol=0, atol=1e-12)
    np.testing.assert_allclose(lcop, [0.67, 0.716666666667], atol=1e-9)
    # Table 1 prints the CoPs rounded to two decimals.
    assert [round(x, 2) for x in lcop] == list(printed)
    cmd = column(csvp, "c_md [-]")
    np.testing.assert_allclose(cmd, [3.33 / (3.33 + 30 * 0.09), 2.5 / (2.5 + 20 * 0.09)], atol=1e-12)
    assert_png(closed_form / "table1.png")


# ----------------------------------------------------------------------------- Fig. 4
def test_fig4_sensitivities_match_finite_differences(closed_form):
    header, rows = read_csv(closed_form / "fig4a.csv")
    data = np.array([[float(x) for x in r] for r in rows])
    phi = np.radians(data[:, 0])
    h = 1e-6
    peaks = {}
    for j, name in enumerate(header[1:], start=1):
        c = float(name.split("c_id=")[1].split()[0])
        fd = (eq7(c, phi + h) - eq7(c, phi - h)) / (2 * h)
        ok = ~np.isnan(data[:, j]) & (np.abs(phi - math.pi / 2) > 1e-3)  # the cone point has no derivative
        np.testing.assert_allclose(data[ok, j], fd[ok], atol=1e-6)
        peaks[c] = np.nanmax(np.abs(data[:, j]))
    # Section 3.1: the angle sensitivity is largest for an impact at the CoP.
    assert max(peaks, key=peaks.get) == 1.0
    header, rows = read_csv(closed_form / "fig4b.csv")
    data = np.array([[float(x) for x in r] for r in rows])
    cid = data[:, 0]
    for j, name in enumerate(header[1:], start=1):
        p = math.radians(float(name.split("phi=")[1].split("deg")[0]))
        fd = (eq7(cid + h, p) - eq7(cid - h, p)) / (2 * h)
        ok = np.abs(cid - 1.0) > 1e-3
        np.testing.assert_allclose(data[ok, j], fd[ok], atol=1e-6)
        if abs(p - math.pi / 2) < 1e-12:
            # ... and at phi = 90 deg the C_ID sensitivity has the constant magnitude 1.
            np.testing.assert_allclose(np.abs(data[ok, j]), 1.0, atol=1e-12)
    assert_png(closed_form / "fig4.png")


# ----------------------------------------------------------------------------- Fig. 5
def test_fig5_region_boundary_is_eq7_at_the_bound(closed_form):
    csvp = closed_form / "fig5.csv"
    phi = np.radians(column(csvp, "phi [deg]"))
    lo, hi = column(csvp, "c_id_lower [-]"), column(csvp, "c_id_upper [-]")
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
    b, c = float(pts["B"]["c_id [-]"]), float(pts["C"]["c_id [-]"])
    assert (b, c) == pytest.approx((0.7793, 1.2207), abs=5e-5)
    assert eq7(b, math.radians(70)) == pytest.approx(0.4, abs=1e-12)
    assert eq7(c, math.radians(70)) == pytest.approx(0.4, abs=1e-12)
    # The text of Section 3.3 reads 0.68 / 1.32: that belongs to phi = 75.3 deg, not 70.
    assert abs(b - 0.68) > 0.09 and abs(c - 1.32) > 0.09
    assert eq7(0.68, math.radians(75.3)) == pytest.approx(0.4, abs=2e-3)
    assert float(pts["A"]["c_id [-]"]) == pytest.approx(0.6) and float(pts["D"]["c_id [-]"]) == pytest.approx(1.4)
    # eq. (40) turns C_ID into an impact point on link 2: l = l_cop + r_cop (C_ID - 1) / C_MD.
    cmd2, rcop2 = 2.5 / (2.5 + 1.8), 2.5 / 6.0
    assert float(pts["B"]["l_link2 [m]"]) == pytest.approx(L_COP_2 + rcop2 * (b - 1) / cmd2, abs=1e-12)
    # The curves are eq. (7).
    header, rows = read_csv(closed_form / "fig6.csv")
    data = np.array([[float(x) for x in r] for r in rows])
    for j, name in enumerate(header[1:], start=1):
        p = math.radians(float(name.split("phi=")[1].split("deg")[0]))
        np.testing.assert_allclose(data[:, j], eq7(data[:, 0], p), atol=1e-9)
    assert_png(closed_form / "fig6.png")


# ----------------------------------------------------------------------------- bad input
def _fig10a_with(tmp_path: Path, edit) -> Path:
    """A problem directory holding one edited copy of fig10a.yaml (robot file alongside)."""
    d = tmp_path / "paper"
    d.mkdir()
    shutil.copy(ROOT / "problems" / "table1_planar.yaml", tmp_path / "table1_planar.yaml")
    data = yaml.safe_load((PAPER / "fig10a.yaml").read_text())
    edit(data)
    (d / "fig10a.yaml").write_text(yaml.safe_dump(data))
    return d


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
    (_set(["figure", "impact", "point"], [0.5, 1.5]), r"figure\.impact\.point\[1\]: expected a point on the link"),
    (_set(["figure", "impact", "point"], "tip"), r"figure\.impact\.point: expected a distance in m from the link's joint, or cop"),
    (_set(["figure", "impact", "angle_deg"], [60, 90]), r"figure\.impact\.angle_deg: expected a single angle"),
    (_set(["figure", "impact", "angle_deg"], 0), r"figure\.impact\.angle_deg: expected impact angles in \(0, 180\)"),
    (_set(["figure", "impact", "force"], -5), r"figure\.impact\.force: expected a positive number in N"),
    (_set(["figure", "impact", "link"], 1), r"figure\.impact\.link: expected the last link \(2\)"),
    (_set(["figure", "impact", "duration"], _DELETE), r"figure\.impact\.duration: expected this required key"),
    (_set(["figure", "controllers"], ["free", "pid"]), r"figure\.controllers\[1\]: expected one of free, ic2"),
    (_set(["figure", "reaction_joints"], [3]), r"figure\.reaction_joints\[0\]: expected an integer <= 2"),
    (_set(["figure", "t_end"], 0.005), r"figure\.t_end: expected a time after the pulse ends"),
    (_set(["figure", "step"], 0.01), r"figure\.step: expected a step at most a fifth"),
    (_set(["figure", "q_deg"], [90]), r"figure\.q_deg: expected a list of 2 finite numbers in deg"),
    (_set(["figure", "id"], "fig99"), r"figure\.id: expected one of table1, fig4"),
    (_set(["figure"], _DELETE), r"figure: expected a `figure:` section"),
    (_set(["figures"], {}), r"figures: expected a known section"),
])
def test_bad_problem_file_is_one_line_exit_2(tmp_path, capsys, edit, match):
    d = _fig10a_with(tmp_path, edit)
    code = main(["reproduce", "--out", str(tmp_path / "out"), "--problems", str(d), "--only", "fig10a"])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert "fig10a.yaml" in err
    assert __import__("re").search(match, err), err


@pytest.mark.parametrize("argv, match", [
    (["--only", "fig99"], r"--only: expected comma-separated ids from table1"),
    (["--only", ","], r"--only: expected comma-separated ids"),
    (["--problems", "/nonexistent/dir"], r"--problems: no such directory"),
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
