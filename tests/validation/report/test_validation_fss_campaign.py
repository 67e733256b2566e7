"""The finite-size-scaling campaign (validation.report.fss_campaign): its cost projection against a
power-law cost (exact), the budget's prefix, the plan's parameters, a small campaign end to end
(its shells equal a direct ``validation.sample`` call; the η section reads them in place of the
study's at the same (g, n_max)), and bad input as one line with exit status 2."""
from __future__ import annotations

import csv
import os
import shutil

import numpy as np
import pytest

from validation import sample
from validation.cli import main as cli_main
from validation.report import cache as RR
from validation.report import fss
from validation.report import fss_campaign as FC

TABLES = os.path.join(os.path.dirname(__file__), "..", "..", "..", "validation", "reports", "scaling")
HEADER = ["g", "nmax", "mass", "chains", "trajectories", "burn_in", "acceptance", "eps", "nleap", "tau1", "tau1_err",
          "gamma1", "gamma1_err", "rel_err1", "chain_seconds", "status", "key"]


def _runs_csv(path, rows):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(HEADER)
        for g, n, chains, traj, burn, secs in rows:
            w.writerow([g, n, "scsa", chains, traj, burn] + [""] * 8 + [secs, "done", "k"])


def test_projected_cost_is_exact_for_a_power_law_cost(tmp_path):
    # per-trajectory cost c n^2.5: measured at 16 and 32 (the smallest g at each), extrapolated to 256
    c = lambda n: 1e-4 * n**2.5  # noqa: E731
    _runs_csv(tmp_path / "scaling_runs.csv", [(0.001, 16, 4, 30, 10, c(16) * 4 * 40),
                                              (0.1, 16, 4, 30, 10, 99.0),   # a larger g: not the one planned from
                                              (0.001, 32, 2, 20, 5, c(32) * 2 * 25)])
    per = FC.trajectory_seconds(str(tmp_path))
    assert per == pytest.approx({16: c(16), 32: c(32)}, rel=1e-12)
    for n in (32, 64, 256):
        run = RR.sample_run(1e-4, n, seed=1, role="fss", **FC.run_parameters(1e-4, n))
        q = run.p
        assert FC.projected_seconds(run, per) == pytest.approx(c(n) * q["chains"] * (q["trajectories"] + q["burn_in"]),
                                                               rel=1e-12)
    with pytest.raises(ValueError, match="no measured per-trajectory cost at n_max = 8"):
        FC.projected_seconds(RR.sample_run(1e-4, 8, seed=1, role="fss", **FC.run_parameters(1e-4, 8)), per)


def test_plan_and_budget_prefix(tmp_path):
    runs = FC.campaign_plan()
    assert [(r.g, r.nmax) for r in runs[:5]] == [(1e-4, 32), (3e-4, 32), (1e-3, 32), (3e-3, 32), (1e-4, 64)]
    assert all(r.p["chains"] == FC.FSS_CHAINS >= 16 for r in runs)
    assert {r.p["mass"] for r in runs if r.nmax >= 128} == {"sce"}
    per = {32: 1.0, 64: 4.0}
    costs = [FC.projected_seconds(r, per) for r in runs]
    cache = str(tmp_path)
    assert FC.within_budget(runs, cache, per, None) == runs
    cut = FC.within_budget(runs, cache, per, sum(costs[:5]) + 0.5 * costs[5])
    assert cut == runs[:5]
    assert FC.within_budget(runs, cache, per, 0.5 * costs[0]) == []


def test_small_campaign_end_to_end(tmp_path, monkeypatch, capsys):
    out = tmp_path / "scaling"
    out.mkdir()
    for name in ("scaling_shells.csv", "scaling_runs.csv", "scaling.md"):
        shutil.copy(os.path.join(TABLES, name), out / name)
    monkeypatch.setattr(FC, "FSS_CHAINS", 4)
    monkeypatch.setattr(FC, "FSS_TRAJECTORIES", 6)
    argv = ["report", "--scaling", "--fss", "--g", "0.001", "--nmax", "16", "--out", str(out), "--workers", "1",
            "--no-progress"]
    assert cli_main(argv + ["--dry-run"]) == 0
    plan = capsys.readouterr().out.splitlines()
    assert plan[0].split()[:5] == ["sample", "g=0.001", "nmax=16", "chains=4", "traj=6"]
    assert plan[-1].startswith("projected: ")
    assert cli_main(argv) == 0
    with open(out / "fss_runs.csv", newline="") as fh:
        (row,) = list(csv.DictReader(fh))
    assert row["status"] == "done" and int(row["chains"]) == 4
    direct = sample(0.001, 16, chains=4, trajectories=6, burn_in=25, seed=2024, mass="scsa")
    camp = fss.read_shells(str(out / "fss_shells.csv"))[0.001][16]
    np.testing.assert_array_equal(camp["gamma"], direct.shell.gamma_static)
    merged = fss.read_all_shells(str(out))
    study = fss.read_shells(str(out / "scaling_shells.csv"))
    np.testing.assert_array_equal(merged[0.001][16]["gamma"], camp["gamma"])   # the campaign's replaces
    np.testing.assert_array_equal(merged[0.001][128]["gamma"], study[0.001][128]["gamma"])   # the others stay
    with open(out / "eta_estimate.csv", newline="") as fh:
        (est,) = list(csv.DictReader(fh))
    assert int(est["chains_min"]) == 4   # the campaign's point has the fewest chains now
    # a second run finds it cached: the dry run says so and costs nothing
    assert cli_main(argv + ["--dry-run"]) == 0
    again = capsys.readouterr().out.splitlines()
    assert again[0].endswith("(cached)") and again[-1].startswith("projected: 0 core-s")


@pytest.mark.parametrize("args, words", [
    (["--fss"], "--fss goes with --scaling"),
    (["--budget", "1"], "--budget goes with --scaling --fss or --dynamics"),
    (["--scaling", "--fss", "--budget", "-1"], "--budget must be a positive number of core-hours"),
    (["--scaling", "--fss", "--nmax", "2"], "--fss needs --nmax >= 4"),
])
def test_bad_input_is_one_line(args, words, tmp_path, capsys):
    assert cli_main(["report", "--out", str(tmp_path), "--no-progress"] + args) == 2
    err = capsys.readouterr().err
    assert words in err and len(err.strip().splitlines()) == 1


def test_no_measured_costs_is_refused_before_any_run(tmp_path, capsys):
    assert cli_main(["report", "--scaling", "--fss", "--out", str(tmp_path), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "no measured per-trajectory cost at n_max = 32" in err and "run the scaling study" in err
    assert len(err.strip().splitlines()) == 1 and not os.path.exists(tmp_path / "cache")
