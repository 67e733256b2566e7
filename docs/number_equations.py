"""Print the printed number of every labelled equation of a LaTeX source, in source order.

    python docs/number_equations.py PAPER.tex        # label<TAB>number, one a line

The paper's source is not part of this repository; this script is how the table in
``sce/equations.py`` was made from it (the table is committed, so nothing at run time needs the
source). The counting follows LaTeX and amsmath:

* ``equation``, ``multline``: one number each (none with ``\\nonumber``/``\\notag``; ``\\tag{x}``
  prints x and does not step the counter);
* ``align``, ``flalign``, ``alignat``, ``gather``, ``eqnarray``: one number per row (rows split at
  ``\\\\`` outside braces and nested environments), less the rows with ``\\nonumber``/``\\notag``;
* starred environments, ``\\[ \\]`` and ``$$`` are unnumbered;
* ``subequations`` (and iopart's ``\\numparts`` ... ``\\endnumparts``) step the counter once and
  number the equations inside 7a, 7b, ...;
* ``\\numberwithin{equation}{section}`` or iopart's ``\\eqnobysec``: numbers section.N, reset per
  section;
* after ``\\appendix`` sections are lettered; the counter restarts in each appendix, printed
  A1 (revtex) or A.1 (iopart and the other classes).
"""
from __future__ import annotations

import re
import string
import sys

__all__ = ["number_equations", "main"]

NUMBERED_ROWS = {"align", "flalign", "alignat", "gather", "eqnarray", "xalignat"}
NUMBERED_ONE = {"equation", "multline"}
_TOKEN = re.compile(
    r"\\[{}%]"                                    # escaped brace or percent: no structure
    r"|\\begin\{(?P<begin>[^}]*)\}|\\end\{(?P<end>[^}]*)\}"
    r"|\\label\{(?P<label>[^}]*)\}|\\tag\*?\{(?P<tag>[^}]*)\}"
    r"|(?P<rowbreak>\\\\)|\\(?P<nonumber>nonumber|notag)(?![A-Za-z])"
    r"|\\(?P<cmd>appendix|numparts|endnumparts|eqnobysec)(?![A-Za-z])"
    r"|\\(?P<section>section)\*?(?![A-Za-z])|\\numberwithin\{equation\}\{section\}(?P<within>)"
    r"|\\documentclass(\[[^\]]*\])?\{(?P<cls>[^}]*)\}"
    r"|(?P<open>\{)|(?P<close>\})")


def _strip_comments(tex: str) -> str:
    # a % not escaped starts a comment that runs to the end of the line
    return re.sub(r"(?<!\\)%[^\n]*", "", tex)


def number_equations(tex: str) -> dict[str, str]:
    """Map every ``\\label`` inside a numbered display of ``tex`` to its printed number, in order.

    A label inside ``subequations`` but outside its inner displays gets the parent number (7).
    Raises ``ValueError`` for an environment closed that was not open.
    """
    tex = _strip_comments(tex)
    doc_class, by_section, appendix, section = "", False, False, 0
    counter, sub = 0, None               # sub: [parent number, letter index] inside subequations
    out: dict[str, str] = {}
    stack: list[str] = []                # open environments
    math = None                          # the current numbered display: {kind, depth, rows...}

    def prefix() -> str:
        if appendix:
            letter = string.ascii_uppercase[section - 1] if section else "A"
            return letter if doc_class.startswith("revtex") else letter + "."
        return f"{section}." if by_section and section else ""

    def next_number() -> str:
        nonlocal counter
        if sub is not None:
            sub[1] += 1
            return sub[0] + string.ascii_lowercase[sub[1] - 1]
        counter += 1
        return prefix() + str(counter)

    def close_row():
        row = math["row"]
        if row["tag"] is not None:
            number = row["tag"]
        elif row["nonumber"] or math["starred"]:
            number = None
        else:
            number = next_number()
        if number is not None:          # a label on an unnumbered row refers to nothing printed
            out.update(dict.fromkeys(row["labels"], number))
        math["row"] = {"labels": [], "nonumber": False, "tag": None}

    def begin_sub():
        nonlocal sub
        sub = [next_number(), 0]

    brace = 0
    for m in _TOKEN.finditer(tex):
        kind = m.lastgroup
        if kind is None:
            continue
        if kind == "cls":
            doc_class = m.group("cls").strip()
        elif kind in ("within",) or (kind == "cmd" and m.group("cmd") == "eqnobysec"):
            by_section = True
        elif kind == "cmd" and m.group("cmd") == "appendix":
            appendix, section, counter = True, 0, 0
        elif kind == "section" and math is None:
            section += 1
            if by_section or appendix:
                counter = 0
        elif kind == "cmd" and m.group("cmd") == "numparts":
            begin_sub()
        elif kind == "cmd" and m.group("cmd") == "endnumparts":
            sub = None
        elif kind == "begin":
            env = m.group("begin").strip()
            stack.append(env)
            base = env.rstrip("*")
            if env == "subequations":
                begin_sub()
            elif math is None and (base in NUMBERED_ROWS or base in NUMBERED_ONE):
                math = {"kind": base, "depth": len(stack), "brace": brace, "starred": env.endswith("*"),
                        "row": {"labels": [], "nonumber": False, "tag": None}}
        elif kind == "end":
            env = m.group("end").strip()
            if not stack or stack[-1] != env:
                raise ValueError(f"\\end{{{env}}} at offset {m.start()} closes "
                                 f"{stack[-1] if stack else 'nothing'}")
            if math is not None and len(stack) == math["depth"]:
                close_row()
                math = None
            if env == "subequations":
                sub = None
            stack.pop()
        elif kind == "open":
            brace += 1
        elif kind == "close":
            brace -= 1
        elif math is not None:
            at_top = len(stack) == math["depth"] and brace == math["brace"]
            if kind == "label":
                math["row"]["labels"].append(m.group("label").strip())
            elif kind == "tag":
                math["row"]["tag"] = m.group("tag").strip()
            elif kind == "nonumber":
                math["row"]["nonumber"] = True
            elif kind == "rowbreak" and at_top and math["kind"] in NUMBERED_ROWS:
                close_row()
        elif kind == "label" and sub is not None and stack and stack[-1] == "subequations":
            out[m.group("label").strip()] = sub[0]
    if stack:
        raise ValueError(f"environment {stack[-1]} is never closed")
    return out


def main(argv=None) -> int:
    """The command line: one LaTeX file; label<TAB>number per line on stdout."""
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python docs/number_equations.py PAPER.tex", file=sys.stderr)
        return 2
    try:
        with open(argv[0], encoding="utf-8") as f:
            table = number_equations(f.read())
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        print(f"number_equations: {exc}", file=sys.stderr)
        return 2
    for label, number in table.items():
        print(f"{label}\t{number}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
