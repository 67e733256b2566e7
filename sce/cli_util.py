"""What every command-line tool of the package shares: one parser class and strict JSON.

* `ArgumentParser`: argparse with a one-line error and exit status 2 for a user's mistake (never a
  usage dump or a traceback).
* `json_value` / `dumps`: JSON output is always strict (no ``NaN`` or ``Infinity`` tokens). The one
  representation of non-finite numbers, everywhere in the package: +∞ and −∞ are the strings
  ``"inf"`` and ``"-inf"`` (as ``nmax`` is written for n_max = ∞); a value that is undefined (NaN, e.g.
  a standard error from a single realization) is ``null``.
"""
from __future__ import annotations

import argparse
import json
import math

import numpy as np

__all__ = ["ArgumentParser", "number_list", "positive_number_list", "json_value", "dumps"]


class ArgumentParser(argparse.ArgumentParser):
    """argparse.ArgumentParser whose errors are one line ``PROG: error: MESSAGE`` and exit status 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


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
