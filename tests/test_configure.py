"""`jaxgran.configure`: importing jaxgran changes no global setting; configure() sets them, whatever the
import order, and refuses what can no longer be done. Each case runs in a fresh interpreter."""

import json
import os
import subprocess
import sys
import textwrap

import pytest

import jaxgran

SENTINEL = "--xla_cpu_use_thunk_runtime=true"  # any flag: it must survive untouched


def run(code: str, **env) -> dict:
    """Run `code` in a fresh interpreter (this environment without the jaxgran/XLA settings, plus
    `env`); it prints one JSON object last."""
    base = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "JAXGRAN_CPU_DEVICES")}
    done = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          env=base | env, timeout=300)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_import_changes_nothing_and_configure_works_after_jax_was_imported():
    out = run("""
        import json, os
        import jax
        import jaxgran
        seen = dict(x64=jax.config.jax_enable_x64, flags=os.environ.get("XLA_FLAGS"),
                    num=jax.config.jax_num_cpu_devices)
        jaxgran.configure(cpu_devices=3)
        print(json.dumps(dict(before=seen, x64=jax.config.jax_enable_x64, flags=os.environ["XLA_FLAGS"],
                              devices=len(jax.devices()), f64=str(jax.numpy.ones(1, "float64").dtype))))
    """, XLA_FLAGS=SENTINEL)
    assert out["before"] == {"x64": False, "flags": SENTINEL, "num": -1}
    assert out["x64"] and out["devices"] == 3 and out["f64"] == "float64"
    assert out["flags"].split() == [SENTINEL, "--xla_force_host_platform_device_count=3"]


@pytest.mark.parametrize("env, expected", [
    ({"JAXGRAN_CPU_DEVICES": "3"}, 3),
    ({"JAXGRAN_CPU_DEVICES": "3", "XLA_FLAGS": "--xla_force_host_platform_device_count=5"}, 3),
    ({"XLA_FLAGS": "--xla_force_host_platform_device_count=5"}, 5),
])
def test_device_count_from_the_environment_regardless_of_import_order(env, expected):
    """`jax` and `jax.numpy` imported before jaxgran (the trap that once left a benchmark on one device)."""
    out = run("""
        import json
        import jax, jax.numpy
        import jaxgran
        jaxgran.configure()
        print(json.dumps(dict(devices=len(jax.devices()))))
    """, **env)
    assert out["devices"] == expected


def test_after_the_backend_started():
    out = run("""
        import json, warnings
        import jax
        n = len(jax.devices())  # starts the backend
        import jaxgran
        jaxgran.configure(cpu_devices=n)  # the count it has: fine
        try:
            jaxgran.configure(cpu_devices=n + 1)
            error = None
        except RuntimeError as e:
            error = str(e)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            jaxgran.configure()  # count not asked for: kept, with a warning (unless it happens to match)
        print(json.dumps(dict(n=n, error=error, warned=len(caught), x64=jax.config.jax_enable_x64,
                              devices=len(jax.devices()))))
    """)  # no count anywhere: JAX starts with 1 CPU device
    assert out["n"] == 1 and out["devices"] == 1 and out["x64"]
    assert "already started with 1 CPU device" in out["error"] and "configure()" in out["error"]
    assert out["warned"] == (jaxgran.config._core_count() != 1)


def test_float64_scene_without_x64_fails_clearly():
    out = run("""
        import json
        import jaxgran
        jaxgran.configure(x64=False)
        try:
            jaxgran.require_dtype(jaxgran.physical())
            error = None
        except RuntimeError as e:
            error = str(e)
        print(json.dumps(dict(error=error, f32=str(jaxgran.require_dtype(jaxgran.physical(dtype="float32"))))))
    """)
    assert "64-bit floats are off" in out["error"] and out["f32"] == "float32"


def test_require_dtype_with_x64_on():
    assert str(jaxgran.require_dtype(jaxgran.physical())) == "float64"  # conftest configured this process
    assert str(jaxgran.require_dtype("float32")) == "float32"


@pytest.mark.parametrize("kwargs, env", [({"cpu_devices": 0}, {}), ({}, {"JAXGRAN_CPU_DEVICES": "two"})])
def test_bad_device_counts(kwargs, env, monkeypatch):
    for key, value in env.items():
        monkeypatch.setenv(key, value)
    with pytest.raises(ValueError, match="integer >= 1"):
        jaxgran.configure(**kwargs)


def test_children_start_with_the_devices_and_core_asked_for_and_this_process_is_restored():
    """`config.children`: a process started in the block (whose parent runs 2 devices) starts JAX with
    one device on the one core asked for; after the block the parent's environment and affinity are back."""
    out = run("""
        import json, os, subprocess, sys
        import jaxgran
        jaxgran.configure(cpu_devices=2)
        before = (os.environ["XLA_FLAGS"], os.sched_getaffinity(0))
        core = min(os.sched_getaffinity(0))
        child = "import json, os, jax; print(json.dumps([len(jax.devices()), sorted(os.sched_getaffinity(0))]))"
        with jaxgran.config.children(1, {core}):
            seen = json.loads(subprocess.run([sys.executable, "-c", child], capture_output=True, text=True).stdout)
        after = (os.environ["XLA_FLAGS"], os.sched_getaffinity(0))
        print(json.dumps(dict(child=seen, core=core, restored=before == after,
                              devices_env=os.environ.get("JAXGRAN_CPU_DEVICES"))))
    """, XLA_FLAGS=SENTINEL)
    assert out["child"] == [1, [out["core"]]] and out["restored"] and out["devices_env"] is None
