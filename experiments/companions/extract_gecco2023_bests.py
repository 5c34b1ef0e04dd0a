"""Read the GECCO 2023 authors' final bests out of their pickles, safely, once.

    python experiments/companions/extract_gecco2023_bests.py GIT_DIR [--commit 42c9840]

GIT_DIR: a clone (or bare mirror) of github.com/AtoosaParsa/gecco-2023. Their `bests{s}.dat` (folder
"exp3 -  polycomputation") are pickles appended once per generation: runs 1 and 2 of their RUNS loop
complete (records 0-499 and 500-999), a third unfinished. The final best of run 1 (record 499, the run
their figures plot) is printed as JSON, with each file's blob id. A restricted unpickler allows numpy's
array and scalar reconstruction and reads their `genome.GENOME` as a plain record; anything else is
refused, so no code of theirs runs. `jaxgran/data/gecco2023_bests.json` holds this output, with the
gains their simulator computes for each material (docs/protocol.md, "GECCO 2023").
"""

import argparse
import io
import json
import pickle
import subprocess
import sys

import numpy as np
from numpy._core import multiarray

FOLDER = "exp3 -  polycomputation"
FINAL = 499  # numGenerations - 1: the last record of run 1


class Record:
    """Stands in for the authors' GENOME: keeps the pickled attributes, nothing else."""

    def __setstate__(self, state):
        if not isinstance(state, dict):
            raise pickle.UnpicklingError("a GENOME record must pickle a dict")
        self.__dict__.update(state)


ALLOWED = {("numpy.core.multiarray", "_reconstruct"): multiarray._reconstruct,
           ("numpy._core.multiarray", "_reconstruct"): multiarray._reconstruct,
           ("numpy.core.multiarray", "scalar"): multiarray.scalar,
           ("numpy._core.multiarray", "scalar"): multiarray.scalar,
           ("numpy", "ndarray"): np.ndarray, ("numpy", "dtype"): np.dtype, ("genome", "GENOME"): Record}


class Restricted(pickle.Unpickler):
    def find_class(self, module, name):
        if (module, name) not in ALLOWED:
            raise pickle.UnpicklingError(f"refused global {module}.{name}")
        return ALLOWED[(module, name)]


def records(data: bytes) -> list:
    stream, out = io.BytesIO(data), []
    while stream.tell() < len(data):
        out.append(Restricted(stream).load())
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("git_dir")
    parser.add_argument("--commit", default="42c9840f826858e4c34df8e20346ba423720af29")
    args = parser.parse_args()
    git = lambda *a: subprocess.run(["git", "-C", args.git_dir, *a], check=True, capture_output=True).stdout
    seeds = {}
    for s in range(1, 6):
        path = f"{FOLDER}/bests{s}.dat"
        best = records(git("show", f"{args.commit}:{path}"))[FINAL]
        seeds[str(s)] = {"blob": git("rev-parse", f"{args.commit}:{path}").decode().strip(), "record": FINAL,
                         "ID": int(best.ID), "age": int(best.age), "stiffness": [float(k) for k in best.genome1],
                         "inputs": [int(best.genome2), int(best.genome3)],
                         "fitnesses": [float(f) for f in best.fitnesses]}
    print(json.dumps({"repo": "AtoosaParsa/gecco-2023", "commit": args.commit, "seeds": seeds}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
