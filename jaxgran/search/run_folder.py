"""The folder of plain files an experiment runs in (`experiment`, `gradient_run`), and its command line.

`hold(out, config)` is held for the whole run: it takes the folder's lock (a second run on the same
folder is refused, not interleaved), refuses a folder that holds a run with other settings, writes
`config.json`, and yields a `RunFolder` whose checkpoint a run saves after every step and resumes
from. Every file it writes is replaced atomically and durably (`write_atomic`): a kill or a power cut
leaves the old file or the new one, never part of one.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import pathlib
import sys
import tempfile
import time
import zipfile
from typing import BinaryIO, Callable, Iterator

import numpy as np

CONFIG, CHECKPOINT, LOCK = "config.json", "checkpoint.npz", "lock"


def write_atomic(path: pathlib.Path, write: Callable[[BinaryIO], None]) -> None:
    """Replace `path` by what `write(file)` writes: into a new temporary file of the same folder, synced
    to disk, renamed over `path`, and the folder synced so that the rename is on disk too."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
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


@contextlib.contextmanager
def hold(out: pathlib.Path, config: dict, may_change: tuple = ()) -> Iterator[RunFolder]:
    """Hold run folder `out` for a run of `config` (JSON data): created if new, locked for the duration
    of the `with` block, and refused with a `ValueError` if another run holds it or if its
    `config.json` differs from `config` in a setting other than those named in `may_change`."""
    out.mkdir(parents=True, exist_ok=True)
    config = json.loads(json.dumps(config))  # as it reads back from config.json (tuples become lists)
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
            differ = {k: (previous.get(k), config.get(k)) for k in sorted(set(previous) | set(config))
                      if k not in may_change and previous.get(k) != config.get(k)}
            if differ:
                raise ValueError(f"{out} holds a run with other settings (old, new): {differ}; use another --out")
        write_atomic(path, lambda file: file.write(json.dumps(config, indent=1).encode()))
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
