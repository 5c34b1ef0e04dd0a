"""`jaxgran.cluster`: two processes of `experiments/studies/evaluate_cluster.py` give what one process gives, and
a population that does not divide by the process count is padded and cut back right."""

import os
import pathlib
import socket
import subprocess
import sys
import time

import jax
import numpy as np
import pytest

import jaxgran
from jaxgran import cluster, evaluation

LAUNCHER = pathlib.Path(__file__).parent.parent / "experiments" / "studies" / "evaluate_cluster.py"
SAMPLES, SEED = 5, 0  # 5: not a multiple of 2 processes, so process 1 evaluates one padding row
SHORT = ["--set", "steps=2000", "--set", "record_start=1000"]  # the `scene` fixture's record, for the launcher


@pytest.fixture(scope="module")
def scene():
    return jaxgran.physical(steps=2000, record_start=1000)


@pytest.fixture(scope="module")
def genomes(scene):
    """The launcher's genomes for `--samples SAMPLES --seed SEED`."""
    return np.random.default_rng(SEED).integers(0, 2, (SAMPLES, scene.n_disks))


@pytest.fixture(scope="module")
def expected(genomes, scene):
    return jaxgran.evaluate(genomes, scene)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _child_env() -> dict:
    """This environment with one CPU device per process; the device count that importing jaxgran here
    put into `XLA_FLAGS` is dropped, or it would override `JAXGRAN_CPU_DEVICES` in the children."""
    flags = [f for f in os.environ.get("XLA_FLAGS", "").split()
             if not f.startswith("--xla_force_host_platform_device_count")]
    return os.environ | {"XLA_FLAGS": " ".join(flags), "JAXGRAN_CPU_DEVICES": "1"}


@pytest.mark.slow
def test_two_processes_equal_one(tmp_path, expected):
    out = tmp_path / "cluster.npz"
    coordinator = f"127.0.0.1:{_free_port()}"
    commands = [[sys.executable, str(LAUNCHER), "--coordinator", coordinator, "--processes", "2",
                 "--process-id", str(i), "--samples", str(SAMPLES), "--seed", str(SEED), *SHORT,
                 "--out", str(out)] for i in range(2)]
    logs = [open(tmp_path / f"process{i}.log", "w+") for i in range(2)]
    processes = [subprocess.Popen(c, stdout=log, stderr=subprocess.STDOUT, env=_child_env())
                 for c, log in zip(commands, logs)]
    deadline = time.monotonic() + 600  # a limit, far above the run: a hang fails instead of blocking
    try:
        codes = [p.wait(timeout=max(1.0, deadline - time.monotonic())) for p in processes]
    except subprocess.TimeoutExpired:
        codes = None
    finally:
        for p in processes:
            if p.poll() is None:
                p.kill()
                p.wait()
    outputs = []
    for log in logs:
        log.seek(0)
        outputs.append(log.read())
        log.close()
    report = "\n".join(f"--- process {i}:\n{text[-4000:]}" for i, text in enumerate(outputs))
    assert codes is not None, f"the two processes ran past 600 s\n{report}"
    assert codes == [0, 0], f"exit codes {codes}\n{report}"
    assert f"{SAMPLES} genomes on 2 processes x 1 devices" in outputs[0], report
    result = np.load(out)
    np.testing.assert_array_equal(result["genomes"], expected.genomes)
    for name in ("andness", "xorness", "gains"):
        np.testing.assert_allclose(result[name], getattr(expected, name), rtol=1e-12, err_msg=name)
    np.testing.assert_array_equal(result["valid"], expected.valid)


class FakeProcesses:
    """`jax` and `multihost_utils` as `cluster` sees them with `count` processes of this process's
    devices: `rank` is whichever process is being played; `process_allgather` returns what real
    processes would send, `gathered[rank]` for each, as JAX gathers it (`tiled`: arrays concatenated
    along axis 0, scalars stacked)."""

    def __init__(self, count):
        self.count, self.rank, self.gathered = count, 0, {}
        self.tree = jax.tree

    def process_count(self):
        return self.count

    def process_index(self):
        return self.rank

    def local_device_count(self):
        return jax.local_device_count()

    def device_count(self):
        return self.count * jax.local_device_count()

    def process_allgather(self, local, tiled=False):
        assert tiled
        self.gathered.setdefault(self.rank, local)
        if len(self.gathered) < self.count:  # not every process has sent yet: echo this one's share
            parts = [local] * self.count
        else:
            parts = [self.gathered[r] for r in range(self.count)]
        join = lambda *x: np.stack(x) if np.ndim(x[0]) == 0 else np.concatenate([np.asarray(v) for v in x])
        return jax.tree.map(join, *parts)


@pytest.mark.slow  # three processes: half a minute or more on 2 cores
def test_uneven_population_over_three_processes(genomes, scene, expected, monkeypatch):
    """5 genomes on 3 processes: `L = ceil(5/3) = 2` rows each, the last process evaluates genome 4 and
    one padding row (a repeat of genome 0); every process ends with the 5 genomes' results, equal to
    one `evaluate` of all 5 bit for bit (a genome's numbers do not depend on its batch,
    `tests/test_replicas.py`), and the `Evaluation` keeps its types (`replicas` an int)."""
    fake = FakeProcesses(3)
    monkeypatch.setattr(cluster, "jax", fake)
    monkeypatch.setattr(cluster, "multihost_utils", fake)
    shares, real = {}, evaluation.evaluate

    def local(mine, scene, n_devices=None, **replica_settings):  # each process's share, evaluated once
        if fake.rank not in shares:
            shares[fake.rank] = (np.array(mine), real(mine, scene, n_devices=n_devices, **replica_settings))
        np.testing.assert_array_equal(mine, shares[fake.rank][0])
        return shares[fake.rank][1]

    monkeypatch.setattr(evaluation, "evaluate", local)
    results = []
    for _ in range(2):  # first every process sends its share, then each gathers all of them
        for fake.rank in range(3):
            results.append(cluster.evaluate(genomes, scene))
    bits = genomes.astype(np.int8)
    np.testing.assert_array_equal(shares[0][0], bits[0:2])
    np.testing.assert_array_equal(shares[1][0], bits[2:4])
    np.testing.assert_array_equal(shares[2][0], bits[[4, 0]])  # one padding row
    for result in results[3:]:
        jax.tree.map(np.testing.assert_array_equal, result, expected)
    for result in results[3:]:
        assert np.ndim(result.replicas) == 0 and result.replicas == expected.replicas, result.replicas


def test_one_process_is_plain_evaluate(genomes, scene, expected):
    assert jax.process_count() == 1
    jax.tree.map(np.testing.assert_array_equal, cluster.evaluate(genomes, scene), expected)


@pytest.mark.parametrize("coordinator, processes, process_id, message", [
    ("127.0.0.1", 2, 0, "HOST:PORT"),
    ("127.0.0.1:x", 2, 0, "HOST:PORT"),
    ("127.0.0.1:1234", 0, 0, "num_processes"),
    ("127.0.0.1:1234", 2, 2, r"process_id must be in \[0, 1\]"),
    ("127.0.0.1:1234", 2, -1, "process_id"),
])
def test_initialize_rejects_bad_arguments(coordinator, processes, process_id, message):
    with pytest.raises(ValueError, match=message):
        cluster.initialize(coordinator, processes, process_id)
