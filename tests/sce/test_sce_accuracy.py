"""sce.accuracy and validation.accuracy_data: the measured accuracy of the theories, shipped as data.

The numbers at measured points are the shipped file's (and the committed report's CSV) exactly; the
interpolation rule is checked against values computed by hand from synthetic points; outside the
measured range the answer is "not measured"; the shipped file is what the generator makes from the
committed CSVs (a hand edit fails); the CLI states the report's shell-1 numbers.
"""
from __future__ import annotations

import csv
import json
import math
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from sce.accuracy import AccuracyData, load_data, measured_accuracy, percent_pm
from sce.solve import _measured, run
from validation import accuracy_data as AD

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "sce" / "data" / "measured_accuracy.json"
STATICS = ROOT / "validation" / "reports" / "table_statics.csv"


def _statics_csv():
    with open(STATICS, newline="") as fh:
        return list(csv.DictReader(fh))


def _data(points):
    """AccuracyData from [(theory, g, nmax, {n: (r, err)})]."""
    return AccuracyData({"header": {"date": None}, "points": [
        {"theory": t, "g": g, "nmax": nm, "n": sorted(sh), "ratio": [sh[k][0] for k in sorted(sh)],
         "ratio_err": [sh[k][1] for k in sorted(sh)]} for t, g, nm, sh in points]})


# ------------------------------------------------------------------------------- measured points
def test_measured_points_are_the_shipped_numbers_exactly():
    doc = json.loads(SHIPPED.read_text(encoding="utf-8"))
    assert doc["points"]
    for p in doc["points"]:
        acc = measured_accuracy(p["g"], p["nmax"], (p["theory"],))
        rows = acc["theories"][p["theory"]]["shells"]
        assert [s["n"] for s in rows] == p["n"]
        assert [s["ratio"] for s in rows] == p["ratio"]
        assert [s["ratio_err"] for s in rows] == p["ratio_err"]
        for s in rows:
            assert s["overestimate"] == 1 / s["ratio"] - 1 and s["overestimate_err"] == s["ratio_err"] / s["ratio"]**2
            assert s["how"] == f"exact data, n_max = {p['nmax']}, g = {p['g']:g}"


def test_measured_points_are_the_report_csv_exactly():
    rows = _statics_csv()
    assert rows
    for r in rows:
        acc = measured_accuracy(float(r["g"]), 20, shells=[int(r["n"])])
        for t in ("SCE", "SCSA"):
            s = acc["theories"][t]["shells"][0]
            assert s["ratio"] == float(r[f"ratio_{t}"]) and s["ratio_err"] == float(r[f"ratio_{t}_err"])


def test_the_shipped_file_is_what_the_generator_makes():
    """Regenerating from the committed CSVs gives the shipped file byte for byte (a hand edit of
    either fails here)."""
    assert AD.render(*AD.collect(AD.REPORT_DIR), AD.collect_dynamics(AD.REPORT_DIR)) == SHIPPED.read_text(encoding="utf-8")
    assert load_data().header["sources"][0]["file"] == "validation/reports/table_statics.csv"


# ------------------------------------------------------------------------------- the rule
def test_interpolation_in_ln_g_against_a_hand_computed_value():
    data = _data([("SCE", 0.1, 20, {1: (0.6, 0.01), 2: (0.7, 0.01)}),
                  ("SCE", 0.4, 20, {1: (0.8, 0.02)})])
    acc = measured_accuracy(0.2, 20, ("SCE",), data=data)["theories"]["SCE"]
    s1, s2 = acc["shells"][:2]
    # ln(0.2/0.1)/ln(0.4/0.1) = 1/2: the mean, error sqrt(0.01² + 0.02²)/2
    assert s1["ratio"] == pytest.approx(0.7, rel=1e-15)
    assert s1["ratio_err"] == pytest.approx(math.sqrt(0.01**2 + 0.02**2) / 2, rel=1e-15)
    assert s1["overestimate"] == pytest.approx(1 / 0.7 - 1, rel=1e-14)
    assert s1["how"] == "interpolated in ln g between exact data at g = 0.1 and 0.4, n_max = 20"
    # shell 2 is measured at one neighbour only
    assert s2["ratio"] is None and s2["text"].startswith("not measured: SCE at shell 2")
    # a quarter of the way in ln g: g = 0.1·4^(1/4)
    q = measured_accuracy(0.1 * 4**0.25, 20, ("SCE",), shells=[1], data=data)["theories"]["SCE"]["shells"][0]
    assert q["ratio"] == pytest.approx(0.75 * 0.6 + 0.25 * 0.8, rel=1e-14)


def test_interpolation_in_ln_g_and_ln_nmax_against_a_hand_computed_value():
    pts = {(0.1, 16): 0.5, (0.4, 16): 0.7, (0.1, 64): 0.6, (0.4, 64): 0.9}
    data = _data([("SCSA", g, nm, {1: (r, 0.01), nm: (r, 0.01)}) for (g, nm), r in pts.items()])
    acc = measured_accuracy(0.2, 32, ("SCSA",), data=data)["theories"]["SCSA"]
    s = acc["shells"][0]
    # halfway in both: the mean of the four; error sqrt(4·(0.01/4)²)
    assert s["ratio"] == pytest.approx((0.5 + 0.7 + 0.6 + 0.9) / 4, rel=1e-14)
    assert s["ratio_err"] == pytest.approx(0.005, rel=1e-14)
    assert "ln g and ln n_max" in s["how"] and "n_max = 16 and 64" in s["how"]
    # shell 16 is measured at n_max = 16 but not at 64
    assert acc["shells"][15]["n"] == 16 and acc["shells"][15]["ratio"] is None
    assert [x["n"] for x in acc["shells"]] == list(range(1, 33))
    # at a measured n_max only g is interpolated: (0.6 + 0.9)/2
    assert measured_accuracy(0.2, 64, ("SCSA",), shells=[1], data=data)["theories"]["SCSA"]["shells"][0]["ratio"] \
        == pytest.approx(0.75, rel=1e-14)


@pytest.mark.parametrize("g, nmax, lattice, word", [
    (0.005, 20, "box", "g = 0.005 is outside"), (6.0, 20, "box", "g = 6 is outside"),
    (0.0, 20, "box", "g = 0 is outside"), (0.1, 200, "box", "n_max = 200 is outside"),
    (0.1, 10, "box", "n_max = 10 is outside"), (0.1, math.inf, "box", "n_max = ∞"),
    (0.1, 20, "disk", "disk lattice"), (0.1, 20, None, "continuous-only")])
def test_outside_the_measured_range_is_not_measured(g, nmax, lattice, word):
    acc = measured_accuracy(g, nmax, shells=[1, 2], lattice=lattice)
    for t, v in acc["theories"].items():
        assert v["measured"] is False and word in v["reason"], v["reason"]
        assert all(s["ratio"] is None and s["overestimate"] is None for s in v["shells"])
        assert all(s["text"].startswith(f"not measured: {t} at shell") for s in v["shells"])


def test_bad_arguments_are_value_errors():
    for kw in (dict(g=-1, nmax=20), dict(g=math.nan, nmax=20), dict(g=0.1, nmax=2.5), dict(g=0.1, nmax=0),
               dict(g=0.1, nmax=20, theories=("RPA",)), dict(g=0.1, nmax=20, lattice="hex")):
        with pytest.raises(ValueError):
            measured_accuracy(**kw)


def test_percent_formats():
    assert percent_pm(0.48273, 0.00543) == "48.27 ± 0.54 %"
    assert percent_pm(0.0385, 0.0038) == "3.85 ± 0.38 %"


# ------------------------------------------------------------------------------- sce.solve
def _report_shell1(g):
    """Per theory (X, σ_X) at shell 1 from the report's CSV: X = theory/sim − 1 = 1/r − 1, σ_X = σ_r/r²."""
    r = next(r for r in _statics_csv() if float(r["g"]) == g and r["n"] == "1")
    out = {}
    for t in ("SCE", "SCSA"):
        ratio, err = float(r[f"ratio_{t}"]), float(r[f"ratio_{t}_err"])
        out[t] = (1 / ratio - 1, err / ratio**2)
    return out


def test_cli_text_states_the_report_numbers_at_shell_1():
    out = subprocess.run([sys.executable, "-m", "sce.solve", "--g", "0.1", "--nmax", "20"], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    want = _report_shell1(0.1)
    for t in ("SCE", "SCSA"):
        m = re.search(rf"^# measured: {t} overestimates Γ at shell 1 by ([\d.]+) ± ([\d.]+) % "
                      rf"\(exact data, n_max = 20, g = 0\.1\)$", out.stdout, re.M)
        assert m, out.stdout
        x, xe = want[t]
        dec = len(m.group(1).split(".")[1])
        assert float(m.group(1)) == round(100 * x, dec) and float(m.group(2)) == round(100 * xe, dec)
    # the SCE's shell-1 error is an order of magnitude above the SCSA's
    assert want["SCE"][0] > 10 * want["SCSA"][0]


def test_cli_json_block_and_the_rest_unchanged():
    res = run(g=0.1, nmax=20)
    doc = json.loads(res.json(), parse_constant=lambda c: pytest.fail(f"non-strict JSON {c}"))
    block = doc["measured_accuracy"]
    assert list(block["theories"]) == ["SCE", "SCSA"]
    x, xe = _report_shell1(0.1)["SCE"]
    assert block["theories"]["SCE"]["shells"][0]["overestimate"] == x
    assert [s["n"] for s in block["theories"]["SCSA"]["shells"]] == list(range(1, 21))
    # the shown theory first; n_max = ∞: null, with the reason
    assert list(_measured(0.1, 20, [1.0], "scsa", "box")["theories"]) == ["SCSA", "SCE"]
    inf = json.loads(run(g=0.1, nmax=math.inf, n=[1, 2]).json())["measured_accuracy"]["theories"]["SCE"]
    assert inf["measured"] is False and inf["shells"][0]["ratio"] is None and "∞" in inf["reason"]
    # every other key is what the solve printed before the block was added
    rest = {k: v for k, v in res.data.items() if k != "measured_accuracy"}
    assert list(rest) == list(res.data)[:-1] and "measured_accuracy" not in rest
    # a non-integer n is no shell
    assert [s["n"] for s in run(g=0.1, nmax=20, n=[1, 2.5, 3]).data["measured_accuracy"]["theories"]["SCE"]["shells"]] \
        == [1, 3]


# ------------------------------------------------------------------------------- the generator
def _report_dir(tmp_path):
    d = tmp_path / "reports"
    d.mkdir()
    for f in ("table_statics.csv", "runs.csv", "report.md"):
        shutil.copy(ROOT / "validation" / "reports" / f, d / f)
    return d


def test_the_generator_reads_the_scaling_csv_too(tmp_path):
    d = _report_dir(tmp_path)
    (d / "scaling").mkdir()
    with open(d / "scaling" / "accuracy.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["theory", "g", "nmax", "n", "ratio", "ratio_err"])  # any column order
        for g in (0.01, 0.1):
            for n in (1, 2, 3):
                w.writerow(["SCE", g, 40, n, 0.5 + 0.1 * n, 0.01])
        w.writerow(["SCE", 0.1, 20, 1, 0.7, 0.004])  # a point the report measured too
        w.writerow(["SCSA", 0.1, 40, 1, "nan", "nan"])  # not measured: left out
    out = tmp_path / "acc.json"
    assert AD.main(["--report", str(d), "--out", str(out)]) == 0
    doc = json.loads(out.read_text(encoding="utf-8"))
    assert [s["file"] for s in doc["header"]["sources"]] == [str(d / "table_statics.csv"),
                                                             str(d / "scaling" / "accuracy.csv")]
    assert doc["header"]["sources"][1]["command"] == AD.SCALING_COMMAND
    data = AccuracyData(doc)
    assert data.nmax_values("SCE") == [20, 40] and data.nmax_values("SCSA") == [20]
    # the report's point and the study's, combined by inverse variance
    r0, e0 = _report_shell1_ratio(0.1)
    w0, w1 = 1 / e0**2, 1 / 0.004**2
    s = measured_accuracy(0.1, 20, ("SCE",), shells=[1], data=data)["theories"]["SCE"]["shells"][0]
    assert s["ratio"] == pytest.approx((w0 * r0 + w1 * 0.7) / (w0 + w1), rel=1e-14)
    assert s["ratio_err"] == pytest.approx((w0 + w1) ** -0.5, rel=1e-14)
    # between n_max 20 and 40: shells 1-3 are measured at both, shell 4 only at 20
    mid = measured_accuracy(0.05, 28, ("SCE",), shells=[1, 4], data=data)["theories"]["SCE"]["shells"]
    assert mid[0]["ratio"] is not None and mid[1]["ratio"] is None
    assert measured_accuracy(0.05, 28, ("SCSA",), data=data)["theories"]["SCSA"]["measured"] is False


def _report_shell1_ratio(g):
    r = next(r for r in _statics_csv() if float(r["g"]) == g and r["n"] == "1")
    return float(r["ratio_SCE"]), float(r["ratio_SCE_err"])


def test_the_writer_takes_the_report_rows():
    """The report build's path: statics table rows -> rows -> the file, as the CLI makes it."""
    with open(STATICS, newline="") as fh:
        table = list(csv.reader(fh))
    rows = AD.rows_from_statics_table(table[0], table[1:], 20)
    assert rows == AD.read_statics(STATICS)
    assert len(rows) == 2 * (len(table) - 1)


def test_the_generator_cli_bad_input(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        AD.main(["--report", str(tmp_path / "none")])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    d = _report_dir(tmp_path)
    (d / "scaling").mkdir()
    (d / "scaling" / "accuracy.csv").write_text("g,nmax,n,ratio\n0.1,20,1,0.5\n")
    with pytest.raises(SystemExit) as e:
        AD.main(["--report", str(d), "--out", str(tmp_path / "x.json")])
    assert e.value.code == 2 and "missing columns" in capsys.readouterr().err


# ----------------------------------------------------------------------------- the measured dynamics
DYNMAP = ROOT / "validation" / "reports" / "dynamics"


def _map_rows(path):
    with open(path, newline="") as fh:
        return [r for r in csv.DictReader(fh) if math.isfinite(float(r["ratio"])) and float(r["ratio_err"]) > 0]


def test_measured_dynamics_are_the_maps_numbers_with_the_smaller_error():
    """At every cell of the committed maps, each class is the map's row with the smaller total error
    (the main map or its largest-scale refinement), to the CSV's digits."""
    rows = {}
    for path in sorted(DYNMAP.glob("**/dynamics_map.csv")):
        for r in _map_rows(path):
            k = (float(r["g"]), int(r["nmax"]), int(r["n2"]))
            if k not in rows or float(r["ratio_err"]) < float(rows[k]["ratio_err"]):
                rows[k] = r
    cells = {(g, nm) for g, nm, _ in rows}
    assert len(cells) >= 20
    for g, nm in cells:
        d = measured_accuracy(g, nm)["dynamics"]
        assert d["measured"] and d["reason"] is None
        want = sorted((k[2], v) for k, v in rows.items() if k[:2] == (g, nm))
        assert [c["n2"] for c in d["classes"]] == [n2 for n2, _ in want]
        for c, (_, r) in zip(d["classes"], want):
            assert (c["ratio"], c["ratio_err"], c["realizations"]) == (float(r["ratio"]), float(r["ratio_err"]),
                                                                      int(r["realizations"]))
    # the refinement's |n|^2 = 1 at g = 0.05, n_max = 8 (R >= 100) beats the map's R = 10
    d = measured_accuracy(0.05, 8)["dynamics"]
    assert d["classes"][0]["source"].endswith("largest/dynamics_map.csv") and d["classes"][0]["realizations"] > 100


def _dyn_data(cells):
    cols = ["n2", "n", "ratio", "ratio_err", "beta", "beta_err", "realizations", "source"]
    return AccuracyData({"header": {"date": None}, "points": [], "dynamics": {"cells": [
        {"g": g, "nmax": nm, "columns": cols,
         "rows": [[k, math.sqrt(k), r, e, None, None, 10, "m.csv"] for k, (r, e) in sorted(cl.items())]}
        for (g, nm), cl in cells.items()]}})


def test_measured_dynamics_text_and_verdict_from_synthetic_cells():
    # classes 1 (|n| = 1), 4 (|n| = 2), 8 (2.83), 9 (3) at n_max = 4: the three at |n| >= 2 enter the mean
    data = _dyn_data({(0.01, 4): {1: (0.93, 0.03), 4: (0.8, 0.01), 8: (0.9, 0.02), 9: (0.85, 0.2)}})
    d = measured_accuracy(0.01, 4, data=data)["dynamics"]
    assert d["measured"] and d["text"][0].endswith("(10 realizations, m.csv)")
    assert "|n|^2 = 1: 0.930 ± 0.030" in d["text"][0]
    w = [1 / 0.01 ** 2, 1 / 0.02 ** 2]   # class 9 is not resolved (error 0.2 > 0.05)
    m = (w[0] * 0.8 + w[1] * 0.9) / sum(w)
    assert f"= {m:.3f} ± {1 / math.sqrt(sum(w)):.3f}" in d["text"][1] and "(2)" in d["text"][1]
    # departing: |0.8 − 1| > 3·0.01 and > 0.02; from |n| = 2 up the resolved classes 4 and 8
    assert d["verdict"].startswith(f"C(t) departs from one exponential by {100 * (1 - m):.1f} ± "
                                   f"{100 / math.sqrt(sum(w)):.1f} % at |n| >= 2 (2 of 3 resolved")
    ok = measured_accuracy(0.01, 4, data=_dyn_data({(0.01, 4): {1: (0.99, 0.01), 2: (1.01, 0.02)}}))["dynamics"]
    assert ok["verdict"].startswith("quasi-linear within 3.0 %")
    # the lines reach the solver's text
    assert any(line.startswith("measured dynamics") for line in
               __import__("sce.accuracy", fromlist=["x"]).accuracy_lines(measured_accuracy(0.01, 4, data=data)))


@pytest.mark.parametrize("g, nmax, lattice, word", [(0.01, 8, "box", "no cell at this (g, n_max); its cells: n_max = 4: g = 0.01"),
                                                    (0.02, 4, "box", "no cell"),
                                                    (0.01, math.inf, "box", "n_max = ∞"),
                                                    (0.01, 4, "disk", "disk lattice"),
                                                    (0.01, 4, None, "continuous-only")])
def test_measured_dynamics_elsewhere_not_measured(g, nmax, lattice, word):
    data = _dyn_data({(0.01, 4): {1: (0.93, 0.03)}})
    d = measured_accuracy(g, nmax, lattice=lattice, data=data)["dynamics"]
    assert not d["measured"] and d["classes"] == [] and word in d["reason"]
    assert d["text"] == [f"Γ_dyn/Γ_stat: not measured ({d['reason']})"]


def test_solver_prints_the_measured_dynamics_where_the_map_has_the_cell():
    rc = subprocess.run([sys.executable, "-m", "sce.solve", "--g", "0.05", "--nmax", "8"], capture_output=True,
                        text=True, cwd=ROOT)
    assert rc.returncode == 0
    r1 = next(r for r in _map_rows(DYNMAP / "largest" / "dynamics_map.csv")
              if (r["g"], r["nmax"], r["n2"]) == ("0.05", "8", "1"))
    assert (f"Γ_dyn/Γ_stat at |n|^2 = 1: {float(r1['ratio']):.3f} ± {float(r1['ratio_err']):.3f}"
            in rc.stdout), rc.stdout[-2000:]
    assert "# Γ_dyn/Γ_stat: not measured" in subprocess.run(
        [sys.executable, "-m", "sce.solve", "--g", "0.1", "--nmax", "20"], capture_output=True, text=True, cwd=ROOT).stdout
