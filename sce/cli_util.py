"""What every command-line tool of the package shares: one parser class and strict JSON.

* `ArgumentParser`: argparse with a one-line error and exit status 2 for a user's mistake (never a
  usage dump or a traceback).
* `output_file` / `output_directory`: an output path checked before any work is done (a known
  suffix, an existing writable parent directory, not a directory), so that a long run is never lost
  to a path that cannot be written; `wrote` says on stderr where each file went.
* `INTERRUPTED`: the exit status of a command stopped by Ctrl-C (128 + SIGINT, as a shell reports it).
* `json_value` / `dumps`: JSON output is always strict (no ``NaN`` or ``Infinity`` tokens). The one
  representation of non-finite numbers, everywhere in the package: +∞ and −∞ are the strings
  ``"inf"`` and ``"-inf"`` (as ``nmax`` is written for n_max = ∞); a value that is undefined (NaN, e.g.
  a standard error from a single realization) is ``null``.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile

import numpy as np

from .equations import with_numbers

__all__ = ["ArgumentParser", "HelpFormatter", "number_list", "positive_number_list", "shown_default", "output_file",
           "output_directory", "wrote", "INTERRUPTED", "json_value", "dumps"]

#: the exit status of a command interrupted by Ctrl-C
INTERRUPTED = 130


class ArgumentParser(argparse.ArgumentParser):
    """argparse.ArgumentParser whose errors are one line ``PROG: error: MESSAGE`` and exit status 2,
    and whose --help (`HelpFormatter` by default) shows defaults and the paper's equation numbers."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


class HelpFormatter(argparse.HelpFormatter):
    """--help with every option's default shown: " (default: X)" appended to a help that does not
    state its default already (a default of None or False is the option's absence, said by its help),
    and every cited equation label followed by its printed number (`sce.equations.with_numbers`)."""

    def _fill_text(self, text, width, indent):
        return super()._fill_text(with_numbers(text), width, indent)

    def _split_lines(self, text, width):
        return super()._split_lines(with_numbers(text), width)

    def _get_help_string(self, action):
        h = action.help or ""
        d = action.default
        if d is None or d is False or d is argparse.SUPPRESS or not action.option_strings:
            return h
        if "%(default)" in h or ("default" in h and shown_default(d) in h):
            return h
        return h + f" (default: {shown_default(d).replace('%', '%%')})"


def shown_default(value) -> str:
    """A default as the user would type it (a list comma-separated)."""
    return ",".join(f"{x:g}" if isinstance(x, float) else str(x) for x in value) \
        if isinstance(value, (list, tuple)) else str(value)


def _writable_directory(opt: str, path: str, d: str):
    """ValueError unless d is a directory in which this process can create a file: os.access
    answers for permissions, a temporary file also for read-only mounts and pseudo-filesystems."""
    if not os.path.isdir(d):
        raise ValueError(f"{opt} {path}: no such directory {d}")
    try:
        if not os.access(d, os.W_OK | os.X_OK):
            raise PermissionError
        with tempfile.TemporaryFile(dir=d):
            pass
    except OSError:
        raise ValueError(f"{opt} {path}: cannot write in directory {d}") from None


def output_file(opt: str, path: str, suffixes: tuple, default_suffix: str | None = None) -> str:
    """The file path the option `opt` names, checked before any work: it ends in one of `suffixes`
    (a name without any suffix gets `default_suffix`, if given), is not a directory, and its
    parent directory exists and is writable. ValueError (one line) otherwise."""
    path = os.fspath(path)
    if os.path.isdir(path):
        raise ValueError(f"{opt} {path}: is a directory; give a file name ending in {', '.join(suffixes)}")
    root, ext = os.path.splitext(path)
    if not ext and default_suffix and not os.path.basename(path).startswith("."):
        path += default_suffix
    elif not path.endswith(tuple(suffixes)):
        raise ValueError(f"{opt} {path}: unknown file type {ext or '(no suffix)'}; expected {', '.join(suffixes)}")
    _writable_directory(opt, path, os.path.dirname(os.path.abspath(path)))
    return path


def output_directory(opt: str, path: str) -> str:
    """The directory the option `opt` names, checked before any work: an existing writable
    directory, or one that can be created (its nearest existing ancestor is a writable
    directory). ValueError (one line) otherwise."""
    path = os.fspath(path)
    if os.path.exists(path) and not os.path.isdir(path):
        raise ValueError(f"{opt} {path}: exists and is not a directory")
    d = os.path.abspath(path)
    while not os.path.exists(d):
        d = os.path.dirname(d)
    _writable_directory(opt, path, d)
    return path


def wrote(path: str, prog: str | None = None):
    """Say on stderr where a file was written."""
    sys.stderr.write(f"{prog + ': ' if prog else ''}wrote {path}\n")


def number_list(text: str) -> list[float]:
    """An argparse type: numbers separated by commas and/or spaces (empty parts skipped)."""
    try:
        return [float(x) for x in text.replace(",", " ").split()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a comma-separated list of numbers, got {text!r}") from None


def positive_number_list(text: str) -> tuple[float, ...]:
    """An argparse type: a non-empty `number_list` of finite numbers > 0."""
    v = number_list(text)
    if not v or any(not math.isfinite(x) or x <= 0 for x in v):
        raise argparse.ArgumentTypeError(f"expected finite numbers > 0, got {text!r}")
    return tuple(v)


def json_value(x):
    """`x` with every float made strict-JSON safe (see the module docstring), recursively through
    dicts, lists, tuples and numpy arrays; numpy scalars become Python numbers."""
    if isinstance(x, dict):
        return {k: json_value(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_value(v) for v in x]
    if isinstance(x, np.ndarray):
        return [json_value(v) for v in x.tolist()]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        x = float(x)
        if math.isnan(x):
            return None
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return x
    return x


def dumps(obj, **kwargs) -> str:
    """json.dumps of `json_value(obj)` with ``allow_nan=False`` (a stray non-finite float is a bug)."""
    return json.dumps(json_value(obj), allow_nan=False, **kwargs)
