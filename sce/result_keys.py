"""The layout of a `sce.solve.run` result, shared by its table (`sce.solve`) and its figure
(`sce.plotting`): which theories a ``--theory`` value shows, and the JSON keys of their Γ and fits.
"""
from __future__ import annotations

import numpy as np

from . import theories as _theories

__all__ = ["BOTH", "shown", "gamma_key", "column", "fits"]

#: the ``--theory`` value that shows every registered theory
BOTH = "both"


def shown(theory):
    """The names of the theories a ``--theory`` value shows, in the registry's order."""
    return _theories.names() if theory == BOTH else (theory,)


def gamma_key(name, what):
    """The JSON key of a mode's Γ of theory ``name``: ``what`` is continuous, discrete_shell or discrete_axis."""
    return f"gamma_{what}" if name == "sce" else f"gamma_{name}_{what}"


def column(modes, name, what):
    """A theory's Γ over the modes (`gamma_key`) as an array (NaN where None)."""
    return np.array([np.nan if m[gamma_key(name, what)] is None else m[gamma_key(name, what)] for m in modes],
                    dtype=float)


def fits(out, name):
    """(continuous fit, discrete fit) JSON objects of theory ``name`` in a ``run`` result."""
    block = out if name == "sce" else out[name]
    return block["fit"], block.get("fit_discrete")
