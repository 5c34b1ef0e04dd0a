import jaxgran

jaxgran.configure()  # float64, one CPU device per core (JAXGRAN_CPU_DEVICES); before anything starts JAX

import numpy as np
import pytest


@pytest.fixture(scope="session")
def short():
    """The physical scene on a record short enough for fast tests (3000 steps, window 1500)."""
    return jaxgran.physical(steps=3000, record_start=1500)


@pytest.fixture(scope="session")
def random_genomes():
    return np.random.default_rng(2022).integers(0, 2, (8, 30))
