"""How much the authors' contact lists change the objectives: gecco2022 against physical.

    python experiments/studies/compare_contact_models.py [--samples 300] [--seed 0] [--out runs/contact_models]

Writes `comparison.json` (per-genome objectives in both models, and a summary) to `--out`. Both models
are compared on single trajectories (one replica, the unperturbed run), so a chaotic case differs by
its spread as well as by the contacts (docs/chaos.md).
"""

import argparse
import json
import pathlib

import jaxgran

jaxgran.configure()  # float64, JAXGRAN_CPU_DEVICES or one CPU device per core: before JAX starts
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from jaxgran.search.runs import run_folder  # noqa: E402

MODELS = ("physical", "gecco2022")  # the presets compared (`fast` is the physical model, coarser)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--samples", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--chunk", type=int, default=50)
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/contact_models"))
    args = parser.parse_args()
    genomes = np.random.default_rng(args.seed).integers(0, 2, (args.samples, 30))
    results = {m: {"andness": [], "xorness": [], "valid": [], "fallback": []} for m in MODELS}
    for start in tqdm(range(0, args.samples, args.chunk), desc="chunks"):
        for model in MODELS:
            out = jaxgran.evaluate(genomes[start:start + args.chunk], jaxgran.preset(model), replicas=1)
            for key, value in (("andness", out.andness), ("xorness", out.xorness), ("valid", out.valid),
                               ("fallback", out.retried)):
                results[model][key] += value.tolist()
    summary = {}
    for key in ("andness", "xorness"):
        phys, gecco = np.array(results["physical"][key]), np.array(results["gecco2022"][key])
        change = np.abs(gecco - phys) / phys
        summary[key] = {"fraction_changed_over_1e-4": float(np.mean(change > 1e-4)),
                        "fraction_changed_over_1e-6": float(np.mean(change > 1e-6)),
                        "median_relative_change": float(np.median(change)),
                        "median_change_where_changed": float(np.median(change[change > 1e-4])) if (change > 1e-4).any() else 0.0,
                        "max_relative_change": float(change.max())}
    summary["physical_retried_fraction"] = float(np.mean(results["physical"]["fallback"]))
    summary["samples"] = args.samples
    args.out.mkdir(parents=True, exist_ok=True)
    record = {"summary": summary, "genomes": ["".join(map(str, g)) for g in genomes], "results": results}
    run_folder.write_json(args.out / "comparison.json", record)
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
