"""The simulation engine: nothing here imports from the API, the CLI or the report.

Modules: `lattice` (compact rfft layout, shells, classes, the discrete SCE Γ on it), `noise` (the
noise convention), `model` (FvK term by FFTs, exact/aliased dealiasing, energy), `integrators`
(euler, etd), `measure` (online statistics, multiple-tau correlator, fits), `runner` (tasks in
segments through any executor, checkpoints, progress), `ensemble` (the Langevin realizations on
the runner), `sampler` (the HMC chains on the runner), `backend` (the array namespace, FFTs and
device of a run: numpy by default, CuPy or PyTorch where installed).
"""
