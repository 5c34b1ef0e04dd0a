"""The scripts under experiments/ as modules, for tests that call their functions."""

import importlib.util
import pathlib
import types

ROOT = pathlib.Path(__file__).resolve().parents[1]


def load(name: str) -> types.ModuleType:
    """The module of script `experiments/*/<name>.py`, imported (its top level run, its `main` not)."""
    spec = importlib.util.spec_from_file_location(name, next((ROOT / "experiments").rglob(f"{name}.py")))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
