"""validation -- a spectral simulator of the dimensionless FvK Langevin equation, an exact HMC
sampler of its equilibrium, and the verdict and report that judge the SCE against them.

Layers (nothing imports from a layer above it):

* `validation.engine` -- lattice, noise, model, integrators, measure, runner, ensemble, sampler;
* `validation.bridge` (the theories on the simulated lattice), `validation.api` (`build_spec`,
  `simulate`, their spec and result types), `validation.io` (result files),
  `validation.richardson` (the time-step extrapolation);
* `validation.sampling` (`sample`: the exact HMC sampler of exp(-2E), its result and states file;
  also ``python -m validation sample``);
* `validation.verdict`, `validation.report` (plan, cache, analysis, figures, tables, text);
* `validation.cli`: ``python -m validation simulate|verdict|report ...`` (``--help`` on each).

>>> from validation import simulate
>>> res = simulate(g=0.5, nmax=8, steps=20000, realizations=4, seed=1)   # doctest: +SKIP
>>> res.shell.gamma_static, res.shell.gamma_static_err                   # doctest: +SKIP
"""
from .api import (BATCH_POINTS, ModeStatistics, SimulationResult, SimulationSpec, Statistics, build_spec,
                  coarse_dt, simulate)
from .engine.integrators import BlowUpError
from .io import HDF5_SUFFIXES, load
from .sampling import SampleResult, StaticStatistics, load_states, sample

__all__ = ["simulate", "SimulationSpec", "SimulationResult", "Statistics", "ModeStatistics", "build_spec",
           "coarse_dt", "BlowUpError", "HDF5_SUFFIXES", "BATCH_POINTS"]
__all__ += ["sample", "SampleResult", "StaticStatistics", "load_states", "load"]
