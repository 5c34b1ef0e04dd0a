"""The folder of plain files an experiment runs in (`experiment`, `gradient_run`), and its command line.

`hold(out, config)` is held for the whole run: it takes the folder's lock (a second run on the same
folder is refused, not interleaved), refuses a folder that holds a run with other settings, writes
`config.json` (the settings, and under `provenance` one record per session that held the folder:
`provenance()`), and yields a `RunFolder`. A run resumes from its checkpoint, rewritten after every
step (`save`, `load`), or from its log, one file per step written once (`append`, `log`), so that a
long run writes each step once, not its whole history every step. Every file it writes is replaced
atomically and durably (`write_atomic`): a kill or a power cut leaves the old file or the new one,
never part of one.
"""

from __future__ import annotations

import contextlib
import fcntl
import functools
import json
import os
import pathlib
import platform
import subprocess
import sys
import secrets
import time
import zipfile
from typing import BinaryIO, Callable, Iterator

import numpy as np

CONFIG, CHECKPOINT, LOCK, LOG = "config.json", "checkpoint.npz", "lock", "generations"
PROVENANCE = "provenance"  # the key of config.json that records where each session came from


@functools.cache
def source() -> tuple[str, bool | None]:
    """`(commit, dirty)` of the checkout this process's jaxgran came from, read once, at the first call
    (jaxgran is imported by then): a long run records the code it runs, not a commit made while it ran.
    "unknown" and None outside a git checkout."""
    root = pathlib.Path(__file__).resolve().parents[3]
    git = lambda *a: subprocess.run(["git", "-C", str(root), *a], capture_output=True, text=True, timeout=10)
    try:
        head = git("rev-parse", "HEAD")
        if head.returncode != 0:
            return "unknown", None
        return head.stdout.strip(), bool(git("status", "--porcelain", "--untracked-files=no").stdout.strip())
    except (OSError, subprocess.SubprocessError):
        return "unknown", None


source()  # at import: the code this process loaded


def provenance() -> dict:
    """Where this process comes from: jaxgran's version and git commit (`source`: "unknown" outside a
    checkout; `dirty`: uncommitted changes), jax and jaxlib versions, the JAX devices (count and kind),
    Python, the host and the command line."""
    import jax
    import jaxlib

    from jaxgran import __version__

    commit, dirty = source()
    devices = jax.devices()
    return {"jaxgran": __version__, "commit": commit, "dirty": dirty, "jax": jax.__version__,
            "jaxlib": jaxlib.__version__, "devices": len(devices), "device_kind": devices[0].device_kind,
            "platform": devices[0].platform, "python": platform.python_version(), "host": platform.node(),
            "command": [sys.executable, *sys.argv], "started": time.strftime("%Y-%m-%dT%H:%M:%S%z")}


def write_atomic(path: pathlib.Path, write: Callable[[BinaryIO], None]) -> None:
    """Replace `path` by what `write(file)` writes: into a new temporary file of the same folder, synced
    to disk, renamed over `path`, and the folder synced so that the rename is on disk too."""
    tmp = path.parent / f".{path.name}.{os.getpid()}.{secrets.token_hex(6)}.tmp"
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)  # an ordinary file: the umask applies
    try:
        with os.fdopen(fd, "wb") as file:
            write(file)
            file.flush()
            os.fsync(file.fileno())
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise
    folder = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(folder)
    finally:
        os.close(folder)


def save_figure(fig, path: pathlib.Path, **savefig) -> None:
    """Save matplotlib figure `fig` to `path` atomically (`write_atomic`), in the format its suffix names
    (`.png`, `.pdf`, `.svg`); `savefig` goes to `Figure.savefig` (`dpi=120`, `bbox_inches="tight"`)."""
    path = pathlib.Path(path)
    write_atomic(path, lambda file: fig.savefig(file, format=path.suffix.lstrip(".").lower(), **savefig))


def read_json(path: pathlib.Path):
    """The JSON data of `path`."""
    return json.loads(pathlib.Path(path).read_text())


def write_json(path: pathlib.Path, data) -> None:
    """Replace `path` by `data` as strict JSON (no NaN or infinity), atomically (`write_atomic`)."""
    write_atomic(path, lambda file: file.write(json.dumps(data, indent=1, allow_nan=False).encode()))


class RunFolder:
    """A held run folder `out` and its `config` (as it reads back from `config.json`)."""

    def __init__(self, out: pathlib.Path, config: dict):
        self.out, self.config = out, config

    def load(self) -> dict | None:
        """The arrays of the checkpoint, or None before the first one; a damaged file is refused."""
        path = self.out / CHECKPOINT
        if not path.exists():
            return None
        try:
            with np.load(path) as saved:
                return dict(saved)  # reads every array, so a truncated or damaged file fails here
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as error:
            raise ValueError(f"{path} is damaged ({error}); delete it to restart the run from the beginning, "
                             "or restore a good copy of it to resume") from None

    def save(self, **arrays) -> None:
        """Replace the checkpoint by `arrays`, atomically and durably."""
        write_atomic(self.out / CHECKPOINT, lambda file: np.savez(file, **arrays))

    def write(self, name: str, write: Callable[[BinaryIO], None]) -> None:
        """Write a result file `name` of the folder (`write_atomic`)."""
        write_atomic(self.out / name, write)

    def append(self, step: int, **arrays) -> None:
        """Write the log entry of `step` (`generations/<step>.npz`), atomically and durably."""
        (self.out / LOG).mkdir(exist_ok=True)
        write_atomic(self.out / LOG / f"{step:06d}.npz", lambda file: np.savez(file, **arrays))

    def log(self) -> list[dict]:
        """The log entries `0, 1, ...` in order, each a dict of arrays; a damaged entry or a gap is refused."""
        paths = sorted((self.out / LOG).glob("[0-9]*.npz")) if (self.out / LOG).exists() else []
        if [p.name for p in paths] != [f"{i:06d}.npz" for i in range(len(paths))]:
            raise ValueError(f"{self.out / LOG} is not a complete log (it holds {[p.name for p in paths]}); restore "
                             "the missing entries, or delete the folder's log to restart the run")
        entries = []
        for path in paths:
            try:
                with np.load(path) as saved:
                    entries.append({k: saved[k] for k in saved.files})  # reads every array: damage fails here
            except (OSError, ValueError, EOFError, zipfile.BadZipFile) as error:
                raise ValueError(f"{path} is damaged ({error}); delete it and the entries after it to resume from "
                                 "the one before, or restore a good copy of it") from None
        return entries


@contextlib.contextmanager
def hold(out: pathlib.Path, config: dict, may_change: tuple = ()) -> Iterator[RunFolder]:
    """Hold run folder `out` for a run of `config` (JSON data): created if new, locked for the duration
    of the `with` block, and refused with a `ValueError` if another run holds it or if its
    `config.json` differs from `config` in a setting other than those named in `may_change`. The
    folder's `provenance` list gains this session's record (`provenance()`); the yielded config is
    the settings alone."""
    try:
        config = json.loads(json.dumps(config, allow_nan=False))  # as it reads back (tuples become lists)
    except ValueError as error:
        raise ValueError(f"a run's settings must be strict JSON, with no NaN or infinity ({error})") from None
    out.mkdir(parents=True, exist_ok=True)
    history = []
    with open(out / LOCK, "a") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ValueError(f"{out} is in use by another run (it holds {out / LOCK}); wait for that run to "
                             "end, or use another --out") from None
        path = out / CONFIG
        if path.exists():
            try:
                previous = json.loads(path.read_text())
            except ValueError as error:
                raise ValueError(f"{path} is damaged ({error}); restore it, or use another --out") from None
            history = previous.pop(PROVENANCE, [])
            differ = {k: (previous.get(k), config.get(k)) for k in sorted(set(previous) | set(config))
                      if k not in may_change and previous.get(k) != config.get(k)}
            if differ:
                raise ValueError(f"{out} holds a run with other settings (old, new): {differ}; use another --out")
        record = {**config, PROVENANCE: history + [provenance()]}
        write_json(path, record)
        yield RunFolder(out, config)


def command(run: Callable[[pathlib.Path, dict], dict], configure: Callable[[], dict],
            out: pathlib.Path | None, name: str) -> int:
    """What an experiment's command line does once its flags are parsed: `run(out, configure())` (`out`
    by default `runs/<name>-<date>-<time>`), then print the summary and the folder. A setting or folder
    refused (`ValueError`) is printed as `error: ...`; returns the exit status, 2 then, else 0."""
    try:
        config = configure()
        out = out or pathlib.Path("runs") / f"{name}-{time.strftime('%Y%m%d-%H%M%S')}"
        summary = run(out, config)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(json.dumps(summary, indent=1))
    print(f"results in {out}")
    return 0
