"""The paper's conclusions tested at an equal budget: the half-adder search three ways (docs/search.md,
"Beyond the paper").

    python experiments/studies/half_adder_arms.py [--out runs/half-adder-arms] [--arms a b c] [--runs 5]
                                          [--population 50] [--generations 250] [--confirm 32]

The half-adder search (NSGA-II on the worst-replica carry and sum contrasts under the superposed drive,
`--functions AND XOR --measure contrast`, physical model), the same seeds and sizes in every arm:
- (a) the paper's 5 x 6 sheet at w = 7 and 10;
- (b) the 5 x 6 sheet at two frequencies farther apart in the spectrum: its quartiles, the 25th and
  75th percentiles of the eigenfrequencies of 64 random materials (`default_rng(0)`), rounded to 0.5,
  so that half of a random sheet's modes lie between them (w = 13.5 and 41.5; 7 and 10 are its 3rd and
  11th percentiles). The paper's conclusion: "frequencies that are further away from each other in the
  spectrum";
- (c) a 10 x 12 sheet (ports by the paper's rule, `scene.sheet`) at w = 7 and 10 ("more particles ...
  more freedom in designing the material").
Each arm is a run folder `--out/<arm>` (`jaxgran.search.runs.experiment`: resumable, settings
refused if changed); every final-front material is confirmed with `--confirm` fresh replicas. Writes
`--out/arms.json`: per arm its scene, wall time, replica-runs, the 5 distinct front materials with
the largest confirmed min(carry, sum) worst-replica contrast, how many distinct front materials are half
adders in every replica (both worst-replica contrasts above 1), the per-run confirmed hypervolumes, and
for (b) and (c) the one-sided Mann-Whitney p of the claim that the arm's hypervolumes are larger than (a)'s.
"""

import argparse
import pathlib
import sys

import jaxgran

jaxgran.configure()
import numpy as np  # noqa: E402
from scipy import stats  # noqa: E402

from jaxgran import evaluation  # noqa: E402
from jaxgran.cli import parse_assignments  # noqa: E402
from jaxgran.scene import sheet_fields  # noqa: E402
from jaxgran.search import confirm  # noqa: E402
from jaxgran.search.runs import experiment, run_folder  # noqa: E402

ARMS = ("a", "b", "c")


def spread_frequencies(samples: int = 64, seed: int = 0) -> tuple[float, float]:
    """Arm (b)'s tones: the 25th and 75th percentiles of the eigenfrequencies (above the spectrum cutoff)
    of `samples` random materials of the paper's sheet, rounded to 0.5."""
    scene = jaxgran.physical()
    genomes = np.random.default_rng(seed).integers(0, 2, (samples, scene.n_disks))
    freqs = evaluation.relax(genomes, scene)[1].frequencies
    modes = freqs[freqs > scene.spectrum_cutoff]
    return tuple(float(np.round(2 * np.percentile(modes, q)) / 2) for q in (25, 75))


def arm_scene(arm: str) -> dict:
    """The Scene field changes of an arm (to the physical preset)."""
    if arm == "a":
        return {}
    if arm == "b":
        return {"frequencies": list(spread_frequencies())}
    fields = sheet_fields(10, 12)
    return {k: list(v) if isinstance(v, tuple) else v for k, v in fields.items()}


def confirmed_min(p: dict) -> float:
    """A front member's confirmed min(carry, sum) worst-replica contrast (`confirm.weakest`: -inf where
    it is invalid)."""
    return confirm.weakest(p["confirmed"], ("and_contrast", "xor_contrast"))


def top(distinct: list, count: int = 5) -> list:
    """The `count` of the `distinct` front materials with the largest `confirmed_min`."""
    return [{"genome": p["genome"], "run": p["run"], "carry_search": p["and_contrast"], "sum_search": p["xor_contrast"],
             "carry_worst": p["confirmed"]["and_contrast"], "sum_worst": p["confirmed"]["xor_contrast"],
             "valid": p["confirmed"]["valid"], "chaotic": p["confirmed"]["chaotic"]}
            for p in sorted(distinct, key=lambda p: -confirmed_min(p))[:count]]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/half-adder-arms"))
    parser.add_argument("--arms", nargs="+", default=list(ARMS), choices=ARMS)
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--population", type=int, default=50)
    parser.add_argument("--generations", type=int, default=250)
    parser.add_argument("--confirm", type=int, default=32)
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help="a Scene change for every arm (e.g. a shorter record for a smoke test)")
    args = parser.parse_args()
    result = {}
    try:
        common = parse_assignments(jaxgran.physical(), args.set)
        for arm in args.arms:
            changes = {**{k: list(v) if isinstance(v, tuple) else v for k, v in common.items()}, **arm_scene(arm)}
            config = experiment.default_config(preset="physical", seed=0, functions=["AND", "XOR"], measure="contrast",
                                               runs=args.runs, population=args.population,
                                               generations=args.generations, confirm=args.confirm, scene=changes)
            summary = experiment.run(args.out / arm, config)
            scene = experiment.scene(config)
            distinct = list({p["genome"]: p for p in run_folder.read_json(args.out / arm / "front.json")}.values())
            result[arm] = {"scene": {"rows": scene.rows, "cols": scene.cols, "frequencies": list(scene.frequencies),
                                     "input_disks": list(scene.input_disks), "output_disk": scene.output_disk},
                           "wall_seconds": summary["wall_seconds"], "replica_runs": summary["replica_runs"],
                           "top": top(distinct),
                           "half_adders": {"in_every_replica": sum(confirmed_min(p) > 1 for p in distinct),
                                           "distinct": len(distinct)},
                           "confirmed_hypervolumes": summary["confirmed_hypervolume"]["per_run"]}
        for arm in sorted(set(result) & {"b", "c"}):
            if "a" in result:
                test = stats.mannwhitneyu(result[arm]["confirmed_hypervolumes"],
                                          result["a"]["confirmed_hypervolumes"], alternative="greater")
                result[arm]["mann_whitney"] = {"U": float(test.statistic), "p_greater_than_a": float(test.pvalue)}
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    run_folder.write_json(args.out / "arms.json", result)
    for arm, r in result.items():
        best = r["top"][0] if r["top"] else None
        print(f"arm {arm} ({r['scene']['rows']}x{r['scene']['cols']} at w = {r['scene']['frequencies']}): "
              + (f"best worst-replica carry {best['carry_worst']}, sum {best['sum_worst']}" if best else "no material")
              + f"; half adders in every replica: {r['half_adders']['in_every_replica']} of "
              f"{r['half_adders']['distinct']} front materials; {r['replica_runs']} replica-runs, "
              f"{r['wall_seconds'] / 60:.1f} min"
              + (f"; hypervolume larger than (a)'s: one-sided Mann-Whitney p = {r['mann_whitney']['p_greater_than_a']:.3g}"
                 if "mann_whitney" in r else ""))
    print(f"results in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
