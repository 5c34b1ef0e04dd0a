import jaxgran

jaxgran.configure()  # float64, one CPU device per core (JAXGRAN_CPU_DEVICES); before anything starts JAX

import numpy as np
import pytest


@pytest.fixture(scope="session")
def short():
    """The physical scene on a record short enough for fast tests (3000 steps, window 1500: the paper's
    10000/5000 shortened 3.3x; 4.4 periods of w = 7 before the record, w = 7 and 10 at DFT bins 4.4, 6.3)."""
    return jaxgran.physical(steps=3000, record_start=1500)


@pytest.fixture(scope="session")
def random_genomes():
    """8 uniform random 6x5 genomes, seed 2022 (arbitrary, fixed: tests state measured facts about them)."""
    return np.random.default_rng(2022).integers(0, 2, (8, 30))
