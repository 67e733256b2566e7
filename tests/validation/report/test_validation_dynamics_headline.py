"""The headline's dynamics block (validation.report.dynamics_headline): its words from synthetic maps
(the smaller-error row of two maps, quasi-linear / departing / |n|² = 1 beyond 3σ), its place in
report.md (after the headline's bullets, rewritten in place, idempotent, removed with the maps) and
the --headline command's errors."""
import math

import pytest

from validation.report import dynamics_headline as DH
from validation.report import main

REPORT = """# Validation report

## Headline

- **g = 1**: something.

## 1. Static structure factor

text
"""


def _map(path, cells):
    """A dynamics_map.csv with rows {(g, n_max): {n2: (ratio, err)}}."""
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = ["g,nmax,n2,ratio,ratio_err,beta,beta_err,realizations"]
    for (g, nm), cl in cells.items():
        lines += [f"{g},{nm},{k},{r},{e},1,0.01,10" for k, (r, e) in sorted(cl.items())]
    path.write_text("\n".join(lines) + "\n")


def test_block_words_from_two_maps(tmp_path):
    # n_max = 4: g = 1 quasi-linear; g = 0.01 departs at |n| >= 2 (classes 4, 5, 8); its |n|^2 = 1 from the
    # second map (smaller error) is 0.9 ± 0.01: beyond 3σ
    _map(tmp_path / "dynamics" / "dynamics_map.csv",
         {(1.0, 4): {1: (1.0, 0.03), 4: (0.99, 0.01)}, (0.01, 4): {1: (1.2, 0.3), 4: (0.8, 0.01), 5: (0.8, 0.01), 8: (0.9, 0.02)}})
    _map(tmp_path / "dynamics" / "largest" / "dynamics_map.csv", {(0.01, 4): {1: (0.9, 0.01)}})
    L = DH.lines(tmp_path)
    assert L[0] == DH.BEGIN and L[-1] == DH.END
    text = "\n".join(L)
    assert "`dynamics/dynamics_map.csv`, `dynamics/largest/dynamics_map.csv`" in text
    line = next(x for x in L if x.startswith("- **n_max = 4**"))
    assert "quasi-linear (every resolved class within 3σ or 2 % of 1) at g = 1;" in line
    w = [1e4, 1e4, 2500]
    m, e = (w[0] * 0.8 + w[1] * 0.8 + w[2] * 0.9) / sum(w), 1 / math.sqrt(sum(w))
    assert f"C(t) departs from one exponential at g = 0.01 (classes |n| >= 2: Γ_dyn/Γ_stat = {m:.3f} ± {e:.3f}" in line
    assert line.endswith("|n|² = 1 departs from 1 beyond 3σ at g = 0.01 (0.900 ± 0.010).")
    assert DH.lines(tmp_path / "none") == []


def test_refresh_places_rewrites_and_removes_the_block(tmp_path):
    md = tmp_path / "report.md"
    md.write_text(REPORT)
    _map(tmp_path / "dynamics" / "dynamics_map.csv", {(1.0, 4): {1: (1.0, 0.03), 4: (0.99, 0.01)}})
    assert DH.refresh(md, tmp_path)
    t1 = md.read_text()
    assert t1.index("- **g = 1**") < t1.index(DH.BEGIN) < t1.index(DH.END) < t1.index("## 1. Static")
    assert t1.replace("\n".join(DH.lines(tmp_path)) + "\n\n", "") == REPORT   # nothing else touched
    assert not DH.refresh(md, tmp_path) and md.read_text() == t1              # idempotent
    _map(tmp_path / "dynamics" / "dynamics_map.csv", {(1.0, 4): {1: (0.5, 0.01)}})
    assert DH.refresh(md, tmp_path) and "departs from 1 beyond 3σ at g = 1 (0.500 ± 0.010)" in md.read_text()
    (tmp_path / "dynamics" / "dynamics_map.csv").unlink()
    assert DH.refresh(md, tmp_path) and md.read_text() == REPORT


def test_headline_command_and_its_errors(tmp_path, capsys):
    (tmp_path / "report.md").write_text(REPORT)
    _map(tmp_path / "dynamics" / "dynamics_map.csv", {(1.0, 4): {1: (1.0, 0.03)}})
    assert main(["--out", str(tmp_path), "--headline"]) == 0
    assert "dynamics headline rewritten" in capsys.readouterr().err and DH.BEGIN in (tmp_path / "report.md").read_text()
    for setup, words in ((lambda d: None, "cannot read"), (lambda d: (d / "report.md").write_text("# no headline\n"),
                                                            "has no '## Headline' section")):
        d = tmp_path / f"x{len(words)}"
        d.mkdir()
        setup(d)
        assert main(["--out", str(d), "--headline"]) == 2
        err = capsys.readouterr().err
        assert words in err and err.count("\n") == 1, err
