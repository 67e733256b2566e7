"""Ensembles: worker-count independence, resume == uninterrupted, Hermitian symmetry, seeds."""
import numpy as np
import pytest

from validation import build_spec, simulate
from validation.engine.ensemble import init_chunk, run_segment, NOISE_BLOCK
from validation.engine.lattice import CompactLattice

ARGS = dict(g=0.3, nmax=4, steps=1024, realizations=6, seed=99, batch=2, burn_in=0.05)


def _same(a, b):
    for x, y, name in ((a.n2class.variance, b.n2class.variance, "class variance"),
                       (a.n2class.gamma_static, b.n2class.gamma_static, "class gamma_static"),
                       (a.shell.gamma_static, b.shell.gamma_static, "shell gamma_static"),
                       (a.shell.C, b.shell.C, "shell C"), (a.n2class.C, b.n2class.C, "class C"),
                       (a.mode.variance, b.mode.variance, "mode variance"),
                       (a.n2class.gamma_dynamic, b.n2class.gamma_dynamic, "class gamma_dynamic"),
                       (a.n2class.gamma_initial, b.n2class.gamma_initial, "class gamma_initial")):
        assert np.array_equal(x, y, equal_nan=True), name


def test_one_and_two_workers_identical():
    a = simulate(**ARGS, workers=1)
    b = simulate(**ARGS, workers=2)
    _same(a, b)


def test_resume_equals_uninterrupted(tmp_path):
    ref = simulate(**ARGS)
    ck = str(tmp_path / "ck")
    seg = 2 * NOISE_BLOCK
    assert simulate(**ARGS, checkpoint=ck, segment=seg, stop_after_segments=5) is None
    assert simulate(**ARGS, checkpoint=ck, segment=seg, stop_after_segments=3) is None
    res = simulate(**ARGS, checkpoint=ck, segment=seg)
    _same(ref, res)
    with pytest.raises(ValueError, match="different parameters"):
        simulate(**dict(ARGS, g=0.31), checkpoint=ck, segment=seg)


def test_realizations_do_not_depend_on_batching():
    """The per-realization seeds make chunks of 2 and of 3 give the same statistics."""
    a = simulate(**ARGS)
    b = simulate(**dict(ARGS, batch=3))
    assert np.allclose(a.n2class.variance, b.n2class.variance, rtol=1e-10)


def test_hermitian_symmetry_is_kept():
    spec = build_spec(0.3, 5, steps=2048, realizations=2, seed=1)
    lat = CompactLattice(5)
    st = init_chunk(spec, 0, 2)
    st = run_segment(spec, st, 2048)
    xi = st["xi"]
    assert lat.hermitian_defect(xi) <= 1e-12 * np.abs(xi).max()
    assert np.all(np.abs(xi[:, 0, 0].imag) == 0)


def test_zero_mode_random_walk_does_not_feed_back():
    """Shifting the zero mode's noise stream leaves every other mode bit-identical."""
    spec = build_spec(0.3, 4, steps=512, realizations=1, seed=2, burn_in=0)
    st = init_chunk(spec, 0, 1)
    st2 = dict(st, xi=st["xi"].copy())
    st2["xi"][:, 0, 0] += 123.0
    a = run_segment(spec, st, 512)["xi"]
    b = run_segment(spec, st2, 512)["xi"]
    assert np.array_equal(a[:, 1:], b[:, 1:]) and np.array_equal(a[:, 0, 1:], b[:, 0, 1:])
    assert np.allclose(b[:, 0, 0] - a[:, 0, 0], 123.0)
