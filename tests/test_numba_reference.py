"""The numba implementation of the physical preset (`benchmarks/numba_reference.py`) against `jaxgran.evaluate`.

The two are written independently (loops over disks and pairs in numba, batched arrays in JAX), so where the
dynamics are regular they must agree to rounding: in the linear regime (drive amplitude 1e-5, no contact
opens) for any material, and for the uniform sheets at the default amplitude. Chaotic cases (many mixed
materials at amplitude 1e-2) differ by percent between any two float64 implementations and are not compared.
"""

import pathlib
import sys

import numpy as np
import pytest

import jaxgran
from jaxgran import measurement

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "benchmarks"))
import numba_reference  # noqa: E402

UNIFORM = np.array([[0] * 30, [1] * 30])


def _compare(ref, out, rtol):
    assert numba_reference.CASES == measurement.DRIVEN
    np.testing.assert_allclose(ref.gains, out.gains, rtol=rtol)
    np.testing.assert_allclose(ref.andness, out.andness, rtol=rtol)
    np.testing.assert_allclose(ref.xorness, out.xorness, rtol=rtol)
    np.testing.assert_allclose(ref.positions, out.relaxation.position, atol=1e-12)
    assert ref.converged.all() and out.relaxation.converged.all() and ref.finite.all()
    np.testing.assert_allclose(ref.band_gap_start, out.band_gap.start, rtol=1e-10)
    np.testing.assert_allclose(ref.band_gap_end, out.band_gap.end, rtol=1e-10)
    modes = out.eigenfrequencies > 1e-3  # the translation mode is sqrt(rounding)
    np.testing.assert_allclose(ref.eigenfrequencies[modes], out.eigenfrequencies[modes], rtol=1e-10)


@pytest.mark.slow  # numba compiles the port: half a minute or more on 2 cores
def test_linear_drive_agrees_to_rounding(short, random_genomes):
    scene = short.replace(amplitude=1e-5)
    genomes = np.concatenate([UNIFORM, random_genomes[:3]])
    ref = numba_reference.evaluate(genomes, scene)
    _compare(ref, jaxgran.evaluate(genomes, scene, replicas=1), rtol=1e-9)  # measured: <= 1e-10


def test_uniform_sheets_agree_at_the_default_amplitude(short):
    ref = numba_reference.evaluate(UNIFORM, short)
    _compare(ref, jaxgran.evaluate(UNIFORM, short, replicas=1), rtol=1e-11)  # measured: ~1e-13


def test_guard_resumes_exactly_as_all_pairs(short, random_genomes):
    """At a strong drive many proofs fail; each failed run resumes over all pairs from its last proven
    state, which is the all-pairs run bit for bit (chaotic or not: the same arithmetic)."""
    loud = short.replace(amplitude=0.03)
    guarded = numba_reference.evaluate(random_genomes[:4], loud)
    exact = numba_reference.evaluate(random_genomes[:4], loud.replace(candidate_shells=None))
    assert guarded.fallback.any() and not guarded.fallback.all() and not exact.fallback.any()
    np.testing.assert_array_equal(guarded.gains, exact.gains)
    np.testing.assert_array_equal(guarded.positions, exact.positions)
