"""The dynamics at every scale in a report's headline: one block of report.md, generated from the
dynamics maps under the report directory (``DIR/dynamics/**/dynamics_map.csv``; per class the map row
with the smaller total error, `validation.accuracy_data.best_classes`), the same cells and verdicts
`sce.solve` prints (`sce.accuracy.dynamics_summary`).

A report build writes the block; ``python -m validation report --out DIR --headline`` rewrites only
this block of DIR/report.md from the maps as they are now (the rest of the report needs its runs'
cache; the maps change on their own schedule). The block sits between two HTML comments.
"""
from __future__ import annotations

import os
from pathlib import Path

from sce.accuracy import DEPART_MIN, dynamics_summary

from ..accuracy_data import best_classes, collect_dynamics

__all__ = ["BEGIN", "END", "lines", "refresh"]

BEGIN = "<!-- dynamics-headline: python -m validation report --out DIR --headline -->"
END = "<!-- /dynamics-headline -->"


def _gs(cells):
    return ", ".join(f"{g:g}" for g in cells) or "none"


def _pm(x, e):
    return f"{x:.3f} ± {e:.3f}"


def lines(report_dir) -> list:
    """The block (BEGIN … END) from the maps under report_dir/dynamics; [] where there are none."""
    maps, _ = collect_dynamics(report_dir)
    cells = best_classes(maps)
    if not cells:
        return []
    names = [p.relative_to(report_dir).as_posix() for p in sorted(Path(report_dir).glob("dynamics/**/dynamics_map.csv"))]
    out = [BEGIN, "", "**Dynamics at every scale** (the dynamics map, exact Langevin dynamics: Γ_dyn/Γ_stat per "
           "|n|² class from the dt → 0 decay of C(t) over [0, 2]/Γ_stat, Γ_stat exact from the sampler; the "
           "paper's quasi-linearity is 1 at every class; sources: "
           + ", ".join(f"`{n}`" for n in names) + "):", ""]
    for nm in sorted({n for _, n in cells}):
        at = [(g, rows) for (g, n), rows in cells.items() if n == nm]
        quasi, dep, unres, low1 = [], [], [], []
        for g, rows in at:
            sm = dynamics_summary(rows, nm)
            v = sm["verdict"]
            (quasi if v.startswith("quasi-linear") else dep if v.startswith("C(t) departs") else unres).append((g, sm))
            r1 = sm["first"]
            if r1["n2"] == 1 and abs(r1["ratio"] - 1) > max(3 * r1["ratio_err"], DEPART_MIN):
                low1.append((g, r1))
        parts = [f"- **n_max = {nm}**: quasi-linear (every resolved class within 3σ or {100 * DEPART_MIN:g} % of 1) at "
                 f"g = {_gs(g for g, _ in quasi)}"]
        if dep:
            big = [(g, sm["large"]) for g, sm in dep if sm["large"] is not None]
            txt = f"C(t) departs from one exponential at g = {_gs(g for g, _ in dep)}"
            if big:
                lo, hi = min(big, key=lambda x: x[1][0]), max(big, key=lambda x: x[1][0])
                txt += (f" (classes |n| >= {nm / 2:g}: Γ_dyn/Γ_stat = {_pm(*lo[1][:2])} at g = {lo[0]:g} … "
                        f"{_pm(*hi[1][:2])} at g = {hi[0]:g})")
            parts.append(txt)
        if unres:
            parts.append(f"not resolved at g = {_gs(g for g, _ in unres)}")
        parts.append("|n|² = 1 departs from 1 beyond 3σ at " + (
            ", ".join(f"g = {g:g} ({_pm(r['ratio'], r['ratio_err'])})" for g, r in low1) if low1 else "no g"))
        out.append("; ".join(parts) + ".")
    out += ["", "Per cell: `dynamics/dynamics.md` and its refinements; `python -m sce.solve --g G --nmax N` prints a "
            "cell's numbers where the map has it.", "", END]
    return out


def refresh(report_md, report_dir) -> bool:
    """Rewrite the block of report_md from the maps under report_dir: between the markers, or (first
    time) after the headline's bullets. Returns whether the file changed; ValueError if report_md
    is missing or has no headline."""
    try:
        with open(report_md, encoding="utf-8") as fh:
            text = fh.read()
    except OSError as e:
        raise ValueError(f"cannot read {report_md}: {e.strerror or e}") from None
    block = "\n".join(lines(report_dir))
    if BEGIN in text and END in text:
        a, b = text.index(BEGIN), text.index(END) + len(END)
        new = text[:a] + block + text[b:] if block else text[:a].rstrip("\n") + "\n\n" + text[b:].lstrip("\n")
    else:
        head = text.find("## Headline")
        nxt = text.find("\n## ", head + 1) if head >= 0 else -1
        if head < 0 or nxt < 0:
            raise ValueError(f"{report_md} has no '## Headline' section followed by another section")
        new = text[:nxt].rstrip("\n") + ("\n\n" + block if block else "") + "\n\n" + text[nxt + 1:]
    if new == text:
        return False
    tmp = f"{report_md}.tmp"
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(new)
    os.replace(tmp, report_md)
    return True

