"""``preimpact campaign``: Parquet batches, summary, resume, a dying worker, bad input.

The Dask tests share one embedded cluster (two worker processes with nannies, one thread
each). Percentiles and exceedance probabilities are recomputed here from the Parquet rows,
and the rows from an in-process evaluation of the same samples (the workers must give the
same numbers bit for bit: the samples are a function of the seed and the case index only).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from dynamics.errors import ConfigError
from planner.campaign import campaign
from planner.campaign.cases import CaseEvaluator
from planner.cli import main

from conftest import PROBLEMS, ROOT

UNCERTAIN = """\
  uncertain:
    contact_along_m: {dist: uniform, low: -0.02, high: 0.02}
    direction_deg: {dist: uniform, low: -5, high: 5}
    impulse_rel: {dist: uniform, rel: 0.1}
    duration_rel: {dist: uniform, rel: 0.2}
    q_deg: {dist: normal, sd: 0.2}
    robot:
      "links[1].mass": {dist: uniform, rel: 0.1}
"""


#: For the analysis base (problems/table1_analyze.yaml strikes link 2's tip: contacts only inwards).
UNCERTAIN_TIP = UNCERTAIN.replace("low: -0.02, high: 0.02", "low: -0.04, high: 0.0")


def write_campaign(tmp_path: Path, base: str = "table1_plan.yaml", cases: int = 300, batch: int = 64,
                   extra: str = "", uncertain: str | None = None, name: str = "camp.yaml") -> Path:
    if uncertain is None:
        uncertain = UNCERTAIN_TIP if base == "table1_analyze.yaml" else UNCERTAIN
    p = tmp_path / name
    p.write_text(f"campaign:\n  base: {PROBLEMS / base}\n  seed: 7\n  cases: {cases}\n  batch: {batch}\n"
                 f"{uncertain}{extra}")
    return p


@pytest.fixture(scope="module")
def client():
    import logging

    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                           silence_logs=logging.CRITICAL)
    cl = Client(cluster)
    yield cl
    cl.close()
    cluster.close()


@pytest.fixture(scope="module")
def planned(client, tmp_path_factory):
    """One campaign over the Table 1 plan with time-domain cases, run on the shared cluster."""
    tmp = tmp_path_factory.mktemp("campaign")
    path = write_campaign(tmp, extra="  time_domain: {cases: 4, controllers: [free, ic2], batch: 2}\n")
    res = campaign(path, out=tmp / "out", plot=tmp / "plots", client=client, progress=False)
    return res, tmp


@pytest.mark.slow
def test_batches_hold_every_case_and_its_parameters(planned):
    res, tmp = planned
    files = sorted((tmp / "out").glob("batch-*.parquet"))
    assert [f.name for f in files] == [f"batch-{b:05d}.parquet" for b in range(5)]  # 300 cases / 64
    t = pq.read_table(files[1])
    assert t.num_rows == 64
    cols = set(t.column_names)
    assert {"problem_hash", "preimpact_version", "seed", "batch", "case", "contact_along_m", "direction_error_rad",
            "q_joint1_rad", "robot_link2_mass_kg", "omega_tilde_joint1", "omega_tilde_joint2",
            "reaction_impulse_joint2_x_Ns", "base_velocity_jump_x_m_s", "base_rate_jump_rad_s",
            "joint_rate_jump_joint2_rad_s", "impulse_Ns"} <= cols
    assert set(t.column("problem_hash").to_pylist()) == {res.problem_hash}
    assert t.column("case").to_pylist() == list(range(64, 128))
    assert set(t.column("batch").to_pylist()) == {1} and set(t.column("seed").to_pylist()) == {7}
    # the workers' rows equal an in-process evaluation of the same cases
    samples = res.uncertainty.sample(64, 7, start=64)
    ref = CaseEvaluator(res.nominal, batch=64).evaluate(samples).columns()
    for k in ("omega_tilde_joint1", "omega_tilde_joint2", "base_rate_jump_rad_s"):
        assert np.array_equal(np.asarray(t.column(k)), ref[k])
    assert np.array_equal(np.asarray(t.column("contact_along_m")), samples["contact_along_m"])
    td = pq.read_table(tmp / "out" / "td-00001.parquet")
    assert td.column("case").to_pylist() == [2, 3]
    assert {"peak_reaction_free_joint1_N", "peak_reaction_ic2_joint2_N", "omega_tilde_ic2_joint1"} <= set(td.column_names)


@pytest.mark.slow
def test_summary_matches_the_rows(planned):
    res, tmp = planned
    import pyarrow as pa

    t = pa.concat_tables([pq.read_table(f) for f in sorted((tmp / "out").glob("batch-*.parquet"))])
    om2 = np.asarray(t.column("omega_tilde_joint2"))
    s = json.loads((tmp / "out" / "summary.json").read_text())
    assert (s["schema_version"], s["kind"]) == (1, "campaign") and s["preimpact_version"]
    st = s["summary"]["statistics"]["omega_tilde_joint2"]
    assert st["p99"] == pytest.approx(np.percentile(om2, 99), rel=1e-12)
    assert st["max"] == pytest.approx(om2.max(), rel=1e-15) and st["cases"] == 300
    ex = s["summary"]["exceedance"]["omega_bound"]
    assert ex["bound"] == [0.05, 0.05]  # the plan's guideline
    assert ex["probability"]["joint2"] == pytest.approx(float((om2 > 0.05).mean()), abs=1e-15)
    assert 0 < ex["probability"]["joint2"] < 1
    assert "peak_reaction_ic2_joint2_N" in s["summary"]["statistics"]
    csv = (tmp / "out" / "summary.csv").read_text().splitlines()
    assert csv[0] == "output,p50,p90,p99,max,mean,cases"
    assert any(line.startswith("omega_tilde_joint2,") for line in csv)
    # sensitivity: SRC for every output, the exact model's local derivatives for every input
    sens = s["summary"]["sensitivity"]
    assert set(sens["src"]["omega_tilde_max"]["coefficients"]) == set(res.uncertainty.columns)
    loc = sens["local"]["omega_tilde_joint2"]
    assert set(loc) == set(res.uncertainty.columns) - {"duration_rel"}  # the pulse duration: time domain only
    assert sum(sens["local_share"]["omega_tilde_joint2"].values()) == pytest.approx(1.0)
    for f in ("omega_histograms.png", "tornado.png", "contact_points.png"):
        assert (tmp / "plots" / f).stat().st_size > 1000


@pytest.mark.slow
def test_local_derivatives_match_finite_differences(planned):
    """The Jacobian sensitivities against central differences of the batched evaluator."""
    res, _ = planned
    from planner.uncertainty import parse

    loc = res.summary["sensitivity"]["local"]["omega_tilde_joint2"]
    robot = res.nominal.robot
    h = 1e-6
    for col, key in (("contact_along_m", "contact_along_m"), ("direction_error_rad", "direction_deg")):
        vals = []
        for sgn in (1, -1):
            x = sgn * h * (180 / np.pi if key == "direction_deg" else 1.0)
            u = parse({key: {"dist": "grid", "values": [x]}}, robot)
            vals.append(CaseEvaluator(res.nominal, batch=1).evaluate(u.sample(1, 0)).omega_tilde[0, 1])
        fd = (vals[0] - vals[1]) / (2 * h)
        assert loc[col]["d_omega_tilde"] == pytest.approx(fd, rel=1e-5, abs=1e-7)


@pytest.mark.slow
def test_a_worker_that_dies_loses_no_row(client, tmp_path, planned):
    """Batch 2's worker process dies mid-task once: the batch is retried elsewhere, every file is there
    and equals the undisturbed run's."""
    res, tmp = planned
    path = write_campaign(tmp_path, extra="  time_domain: {cases: 4, controllers: [free, ic2], batch: 2}\n")
    marker = tmp_path / "killed"
    before = set(client.scheduler_info()["workers"])
    got = campaign(path, out=tmp_path / "out", client=client, progress=False,
                   fault={"kill_batch": 2, "marker": str(marker)})
    assert marker.exists()  # the fault fired: a worker died
    for _ in range(100):  # the nanny restarts it
        if len(client.scheduler_info()["workers"]) == 2:
            break
        time.sleep(0.1)
    assert set(client.scheduler_info()["workers"]) != before
    assert got.problem_hash == res.problem_hash
    for b in range(5):
        a = pq.read_table(tmp / "out" / f"batch-{b:05d}.parquet")
        c = pq.read_table(tmp_path / "out" / f"batch-{b:05d}.parquet")
        assert a.equals(c)
    assert got.summary["statistics"] == res.summary["statistics"]


def test_resume_skips_matching_batches_and_refuses_others(client, tmp_path):
    path = write_campaign(tmp_path, base="table1_analyze.yaml", cases=200, batch=50)
    out = tmp_path / "out"
    first = campaign(path, out=out, client=client, progress=False)
    stamp = {f.name: f.stat().st_mtime_ns for f in out.glob("batch-*.parquet")}
    (out / "batch-00002.parquet").unlink()
    again = campaign(path, out=out, client=client, progress=False, resume=True)
    assert again.batches_resumed == 3
    for name, t in stamp.items():
        if name != "batch-00002.parquet":
            assert (out / name).stat().st_mtime_ns == t
    assert again.summary == first.summary
    with pytest.raises(ConfigError, match=r"--out: expected an output directory without batch files, or --resume"):
        campaign(path, out=out, client=client, progress=False)
    other = write_campaign(tmp_path, base="table1_analyze.yaml", cases=200, batch=50, name="other.yaml",
                           uncertain=UNCERTAIN_TIP.replace("low: -5, high: 5", "low: -6, high: 6"))
    with pytest.raises(ConfigError, match=r"batch-00000.parquet: --resume: expected a batch file of this campaign "
                                          r"\(hash [0-9a-f]{16}, seed 7, .*got hash [0-9a-f]{16}"):
        campaign(other, out=out, client=client, progress=False, resume=True)
    # more cases resume the same campaign: only the new batches run
    more = write_campaign(tmp_path, base="table1_analyze.yaml", cases=260, batch=50, name="more.yaml")
    grown = campaign(more, out=out, client=client, progress=False, resume=True)
    assert grown.batches_resumed == 4 and grown.cases == 260
    # and fewer cases read only their own batches
    again = campaign(path, out=out, client=client, progress=False, resume=True)
    assert again.batches_resumed == 4 and again.summary == first.summary


def _hashes(out: Path) -> dict:
    return {f.name: (f.stat().st_mtime_ns, hashlib.sha256(f.read_bytes()).hexdigest())
            for f in sorted(out.glob("batch-*.parquet"))}


@pytest.mark.slow
def test_killed_campaign_resumes_without_recomputing(tmp_path, client):
    """The CLI killed halfway (SIGKILL to its process group), then --resume: the finished batch files
    are untouched and the summary equals an uninterrupted run's."""
    path = write_campaign(tmp_path, base="table1_analyze.yaml", cases=3000, batch=25)
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    cmd = [sys.executable, "-m", "planner.cli", "campaign", str(path), "--workers", "1", "--out", str(out)]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list(out.glob("batch-*.parquet"))) < 40:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done = _hashes(out)
    assert 40 <= len(done) < 120, len(done)
    rc = subprocess.run(cmd + ["--resume", "--json"], env=env, capture_output=True, text=True, timeout=300)
    assert rc.returncode == 0, rc.stderr
    after = _hashes(out)
    assert len(after) == 120
    assert {k: after[k] for k in done} == done  # untouched: same mtime and bytes
    resumed = json.loads(rc.stdout)
    assert resumed["batches_resumed"] == len(done)
    whole = campaign(path, out=tmp_path / "whole", client=client, progress=False)
    assert resumed["summary"]["statistics"] == json.loads(json.dumps(whole.to_dict()))["summary"]["statistics"]


@pytest.mark.slow
def test_unreachable_scheduler_is_one_line(tmp_path, capsys):
    path = write_campaign(tmp_path, base="table1_analyze.yaml", cases=10, batch=5)
    t0 = time.monotonic()
    rc = main(["campaign", str(path), "--scheduler", "tcp://127.0.0.1:9", "--out", str(tmp_path / "o")])
    took = time.monotonic() - t0
    err = capsys.readouterr().err
    assert rc == 2 and took < 10
    assert err.count("\n") == 1
    assert err.startswith("preimpact: error: <command line>: --scheduler: expected the address of a running Dask "
                          "scheduler, got 'tcp://127.0.0.1:9' (no answer within 5 s")


BAD = [
    ("campaign:\n  seed: 1\n  cases: 10\n  uncertain: {{}}\n", r"camp.yaml: campaign.base: expected this required key"),
    ("campaign:\n  base: nowhere.yaml\n  seed: 1\n  cases: 10\n  uncertain: {{}}\n",
     r"camp.yaml: campaign.base: expected the path of a plan, analysis or simulation problem file .*got 'nowhere.yaml'"),
    ("campaign:\n  base: {A}\n  seed: 1\n  cases: 0\n  uncertain: {{}}\n", r"campaign.cases: expected an integer >= 1"),
    ("campaign:\n  base: {A}\n  seed: 1\n  cases: 10000000\n  uncertain: {{}}\n",
     r"campaign.cases: expected an integer <= 5000000"),
    ("campaign:\n  base: {A}\n  seed: 1\n  cases: 10\n  batch: 0\n  uncertain: {{}}\n",
     r"campaign.batch: expected an integer >= 1"),
    ("campaign:\n  base: {A}\n  seed: -1\n  cases: 10\n  uncertain: {{}}\n", r"campaign.seed: expected an integer >= 0"),
    ("campaign:\n  base: {A}\n  seed: 1\n  cases: 10\n", r"campaign.uncertain: expected a mapping of uncertain inputs"),
    ("campaign:\n  base: {A}\n  seed: 1\n  cases: 10\n  uncertain: {{}}\n  workers: 3\n",
     r"campaign.workers: expected one of the known keys"),
    ("campaign:\n  base: {A}\n  seed: 1\n  cases: 10\n  uncertain: {{}}\n  time_domain: {{cases: 11}}\n",
     r"campaign.time_domain.cases: expected at most campaign.cases \(10\)"),
    ("campaign:\n  base: {A}\n  seed: 1\n  cases: 10\n  uncertain: {{}}\n  time_domain: {{cases: 2, controllers: [ic3]}}\n",
     r"campaign.time_domain.controllers\[0\]: expected one of free, locked, pd, ctc, ic2"),
    ("campaign:\n  base: {A}\n  seed: 1\n  cases: 20000\n  uncertain: {{}}\n  time_domain: {{cases: 20000, robot: nominal}}\n",
     r"campaign.time_domain.cases: expected time-domain work within 2000 simulated seconds"),
    ("campaign:\n  base: {A}\n  seed: 1\n  cases: 2000\n  uncertain: {{}}\n  time_domain: {{cases: 501}}\n",
     r"campaign.time_domain.cases: expected at most 500 time-domain cases with robot: case"),
    ("campaign:\n  base: {A}\n  seed: 1\n  cases: 10\n  uncertain: {{contact_along_m: {{dist: uniform, low: -0.1, high: 0.01}}}}\n",
     r"uncertain.contact_along_m: expected deviations that keep the contact on link 2 \(\[0, 1\] m along it; nominal 1 m\)"),
    ("campaign:\n  base: {A}\n  seed: 1\n  cases: 10\n  uncertain: {{contact_along_m: {{dist: gauss}}}}\n",
     r"campaign.uncertain.contact_along_m.dist: expected one of uniform"),
    ("campaign:\n  base: {A}\n  seed: 1\n  cases: 10\n  uncertain: {{robot: {{'links[7].mass': {{dist: uniform, rel: 0.1}}}}}}\n",
     r"campaign.uncertain.robot.'links\[7\].mass': expected a robot parameter name"),
    ("campaign:\n  base: {A}\n  seed: 1\n  cases: 10\n  uncertain: {{approach_velocity_rel: {{dist: uniform, rel: 0.1}}}}\n",
     r"uncertain.approach_velocity_rel: expected a base problem with an approach speed"),
    ("campaign:\n  base: {A}\n  seed: 1\n  cases: 10\n  uncertain: {{target_mass_rel: {{dist: uniform, rel: 0.1}}}}\n",
     r"uncertain.target_mass_rel: expected a campaign.target"),
    ("campaign:\n  base: {I}\n  seed: 1\n  cases: 10\n  uncertain: {{}}\n",
     r"campaign.base: expected a plan that meets its hard guidelines, got infeasible_bound.yaml: .*omega_bound"),
    ("campaign:\n  base: {S}\n  seed: 1\n  cases: 10\n  uncertain: {{}}\n  time_domain: {{cases: 2}}\n",
     r"campaign.time_domain: expected no time_domain for a spatial robot"),
]


@pytest.mark.parametrize("text, match", BAD)
def test_bad_campaign_files(tmp_path, capsys, text, match):
    p = tmp_path / "camp.yaml"
    p.write_text(text.format(A=PROBLEMS / "table1_analyze.yaml", I=PROBLEMS / "infeasible_bound.yaml",
                             S=PROBLEMS / "spatial_iiwa_analyze.yaml"))
    rc = main(["campaign", str(p), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert err.count("\n") == 1 and err.startswith("preimpact: error: ")
    assert re.search(match, err), err


@pytest.mark.parametrize("argv, match", [
    (["--workers", "0"], r"--workers: expected an integer in \[1, 256\], got 0"),
    (["--workers", "two"], r"--workers: expected a positive integer, got 'two'"),
    (["--workers", "2", "--scheduler", "tcp://127.0.0.1:9"], r"--workers: expected no --workers with --scheduler"),
])
def test_bad_options(tmp_path, capsys, argv, match):
    path = write_campaign(tmp_path, base="table1_analyze.yaml", cases=10, batch=5)
    rc = main(["campaign", str(path), "--out", str(tmp_path / "o"), *argv])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1
    assert re.search(match, err), err


@pytest.mark.slow
def test_time_domain_agrees_with_the_impulse_model(planned):
    """A 10 ms pulse on free joints: the simulated Omega~ is the impulsive model's to a few per cent
    (independent: the time-domain integrator against the impulse equations)."""
    res, tmp = planned
    fast = pq.read_table(tmp / "out" / "batch-00000.parquet")
    import pyarrow as pa

    td = pa.concat_tables([pq.read_table(f) for f in sorted((tmp / "out").glob("td-*.parquet"))])
    cases = td.column("case").to_pylist()
    assert cases == list(range(4))
    for j in ("joint1", "joint2"):
        f = np.asarray(fast.column(f"omega_tilde_{j}"))[cases]
        s = np.asarray(td.column(f"omega_tilde_free_{j}"))
        assert np.all(np.abs(s / f - 1) < 0.05), (s, f)
    # IC2 cuts the peak reaction of every case
    for j in ("joint1", "joint2"):
        assert np.all(np.asarray(td.column(f"peak_reaction_ic2_{j}_N")) < np.asarray(td.column(f"peak_reaction_free_{j}_N")))


@pytest.mark.slow
def test_shipped_campaign_scaled_down(client, tmp_path):
    """problems/table1_campaign.yaml as shipped, with fewer cases."""
    import yaml

    data = yaml.safe_load((PROBLEMS / "table1_campaign.yaml").read_text())
    c = data["campaign"]
    assert (c["cases"], c["time_domain"]["cases"]) == (10000, 200)
    c.update(base=str(PROBLEMS / c["base"]), cases=1000)
    c["time_domain"].update(cases=2, batch=2, robot="nominal")  # robot: case rebuilds the loops (slow)
    path = tmp_path / "t1.yaml"
    path.write_text(yaml.safe_dump(data))
    res = campaign(path, out=tmp_path / "out", plot=tmp_path / "plots", client=client, progress=False)
    assert len(list((tmp_path / "out").glob("batch-*.parquet"))) == 2
    assert res.summary["exceedance"]["omega_bound"]["probability_any"] > 0
    # what moves the contact against link 2's CoP drives Omega~ most (exact model's local shares): +-10 %
    # of link 2's inertia or mass moves l_cop = rho + I / (m rho) (eq. 12) by 4 cm, the contact error is 2 cm
    top = res.summary["sensitivity"]["local_ranking"]["omega_tilde_joint2"][:3]
    assert set(top) == {"contact_along_m", "robot_link2_inertia_kgm2", "robot_link2_mass_kg"}


@pytest.mark.slow
def test_every_key_and_column_is_documented(planned):
    """The JSON key paths, Parquet and CSV columns against README's '### `campaign`' reference tables."""
    import pyarrow as pa
    from test_output_reference import BANNED, _alternation, documented, flatten

    res, tmp = planned
    robot = res.nominal.robot
    doc = json.loads((tmp / "out" / "summary.json").read_text())
    subs = {"<joint>": robot.joint_names, "<controller>": ("free", "ic2"), "<axis>": ("x", "y", "z"),
            "<actuator>": robot.actuator_names, "<input>": tuple(res.uncertainty.columns),
            "<output>": tuple(doc["summary"]["statistics"]),
            "<stat>": ("p50", "p90", "p99", "max", "mean", "cases", "non_finite")}
    pats = []
    for k in documented("campaign"):
        rx = re.escape(k)
        for ph, names in subs.items():
            rx = rx.replace(re.escape(ph), _alternation(names))
        pats.append(re.compile(rx + r"\Z"))
    td = pa.concat_tables([pq.read_table(f) for f in sorted((tmp / "out").glob("td-*.parquet"))])
    emitted = (flatten(doc) + pq.read_table(tmp / "out" / "batch-00000.parquet").column_names + td.column_names
               + (tmp / "out" / "summary.csv").read_text().splitlines()[0].split(","))
    missing = [k for k in dict.fromkeys(emitted) if not any(p.match(k) for p in pats)]
    assert not missing, missing[:20]
    assert not [k for k in emitted if BANNED.search(k)]


@pytest.mark.slow
def test_spatial_campaign(client, tmp_path):
    """The iiwa analysis (at: best on the flange capsule) as a base: cone-angle direction errors, the
    13-DOF kernel on the workers, summary per joint."""
    p = tmp_path / "iiwa.yaml"
    p.write_text(f"campaign:\n  base: {PROBLEMS / 'spatial_iiwa_analyze.yaml'}\n  seed: 3\n  cases: 120\n  batch: 40\n"
                 "  uncertain:\n    direction_deg: {dist: uniform, low: 0, high: 5}\n"
                 "    contact_across_m: {dist: uniform, low: 0, high: 0.005}\n"
                 "    robot: {'links[6].mass': {dist: uniform, rel: 0.1}}\n")
    res = campaign(p, out=tmp_path / "out", client=client, progress=False)
    st = res.summary["statistics"]
    assert {f"omega_tilde_joint{i}" for i in range(1, 8)} <= set(st)
    assert "base_angular_velocity_jump_norm_rad_s" in st and st["omega_tilde_joint7"]["cases"] == 120
    t = pq.read_table(tmp_path / "out" / "batch-00001.parquet")
    assert {"direction_azimuth_rad", "contact_across_azimuth_rad", "reaction_impulse_joint7_z_Ns"} <= set(t.column_names)


def test_progress_bar_on_a_terminal_and_lines_otherwise():
    import io

    from planner.campaign.engine import Progress

    class Tty(io.StringIO):
        def isatty(self):
            return True

    tty, plain = Tty(), io.StringIO()
    for stream in (tty, plain):
        pr = Progress(2, stream=stream)
        for i in range(2):
            pr.update({"kind": "impulse", "index": i, "count": 10, "seconds": 0.1})
    assert tty.getvalue().count("\r") == 2 and "[##############################] 2/2 batches" in tty.getvalue()
    assert plain.getvalue().splitlines()[0].startswith("preimpact: campaign: impulse batch 0 done (10 cases")
    assert "\r" not in plain.getvalue() and len(plain.getvalue().splitlines()) == 2


def test_library_entry_point():
    """``planner.campaign(path, ...)`` before and after the package's submodules are imported."""
    import subprocess

    code = ("import planner, inspect; f = planner.campaign; assert callable(f); "
            "import planner.campaign.run; assert callable(planner.campaign); "
            "assert planner.CampaignResult.__name__ == 'CampaignResult'; "
            "from planner.campaign.run import campaign as g; import sys; m = sys.modules['planner.campaign']; "
            "assert callable(m) and inspect.signature(g).parameters['workers'].default == 1")
    subprocess.run([sys.executable, "-c", code], check=True, env=dict(os.environ, PYTHONPATH=str(ROOT)))


@pytest.mark.slow
def test_simulation_problem_as_base(client, tmp_path):
    """problems/table1_simulate.yaml (Fig. 11: 100 N for 0.1 s at link 2's tip from t = 0.5 s): its pulse
    is the nominal impulse (10 N s), its start the time-domain cases' start."""
    p = tmp_path / "sim.yaml"
    p.write_text(f"campaign:\n  base: {PROBLEMS / 'table1_simulate.yaml'}\n  seed: 5\n  cases: 40\n  batch: 20\n"
                 "  uncertain:\n    contact_along_m: {dist: uniform, low: -0.05, high: 0.0}\n"
                 "    start_s: {dist: uniform, low: -0.01, high: 0.01}\n"
                 "  time_domain: {cases: 2, controllers: [free], batch: 2, robot: nominal}\n")
    res = campaign(p, out=tmp_path / "out", client=client, progress=False)
    assert res.base["kind"] == "simulation" and res.nominal.impulse_Ns == pytest.approx(10.0)
    assert res.nominal.start_s == pytest.approx(0.5) and res.nominal.duration_s == pytest.approx(0.1)
    fast = pq.read_table(tmp_path / "out" / "batch-00000.parquet")
    td = pq.read_table(tmp_path / "out" / "td-00000.parquet")
    assert np.allclose(np.asarray(fast.column("impulse_Ns")), 10.0)
    # a 0.1 s pulse is not impulsive: the time-domain Omega~ is of the same order, not equal
    ratio = np.asarray(td.column("omega_tilde_free_joint2")) / np.asarray(fast.column("omega_tilde_joint2"))[:2]
    assert np.all((ratio > 0.3) & (ratio < 3.0)), ratio
