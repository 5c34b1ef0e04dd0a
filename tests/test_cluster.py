"""`jaxgran.cluster`: two processes of `experiments/evaluate_cluster.py` give what one process gives."""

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
from jaxgran import cluster

LAUNCHER = pathlib.Path(__file__).parent.parent / "experiments" / "evaluate_cluster.py"
SAMPLES, SEED = 6, 0
SHORT = ["--set", "steps=2000", "--set", "record_start=1000"]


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


def test_two_processes_equal_one(tmp_path, expected):
    out = tmp_path / "cluster.npz"
    coordinator = f"127.0.0.1:{_free_port()}"
    commands = [[sys.executable, str(LAUNCHER), "--coordinator", coordinator, "--processes", "2",
                 "--process-id", str(i), "--samples", str(SAMPLES), "--seed", str(SEED), *SHORT,
                 "--out", str(out)] for i in range(2)]
    logs = [open(tmp_path / f"process{i}.log", "w+") for i in range(2)]
    processes = [subprocess.Popen(c, stdout=log, stderr=subprocess.STDOUT, env=_child_env())
                 for c, log in zip(commands, logs)]
    deadline = time.monotonic() + 600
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
