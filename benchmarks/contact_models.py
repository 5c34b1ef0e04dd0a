"""What the paper's contact model costs against the physical one, per evaluation, side by side in one process.

    python benchmarks/contact_models.py [--genomes 64] [--repeats 6] [--seed 5]

`jaxgran.gecco2022()` (the authors' Verlet lists, emulated exactly) and `jaxgran.physical()`, float64,
one replica, all devices: the same random genomes evaluated by each, once to compile, then `--repeats`
rounds, the order swapped every round so that a change in the machine's load hits both
(`speed_accuracy.costs`). Printed: wall ms per evaluation of each (best round, median in brackets),
gecco2022/physical of the best rounds and of the medians, and how many genomes each retried over a wider
table (`Evaluation.retried`).
"""

import argparse

import jaxgran

jaxgran.configure()  # float64, JAXGRAN_CPU_DEVICES or one CPU device per core: before JAX starts
import jax  # noqa: E402
import numpy as np  # noqa: E402

from speed_accuracy import costs  # noqa: E402  (this folder)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--genomes", type=int, default=64)
    parser.add_argument("--repeats", type=int, default=6)
    parser.add_argument("--seed", type=int, default=5)
    args = parser.parse_args()
    scenes = {"physical": jaxgran.physical(), "gecco2022": jaxgran.gecco2022()}
    genomes = np.random.default_rng(args.seed).integers(0, 2, (args.genomes, 30))
    ms = costs(scenes, genomes, args.repeats)
    print(f"{args.genomes} genomes (seed {args.seed}), float64, 1 replica, {jax.local_device_count()} devices, "
          f"{args.repeats} alternating rounds: wall ms per evaluation, best (median)")
    for name, m in ms.items():
        print(f"  {name:<10} {m['ms_per_eval']:7.2f} ({m['median_ms_per_eval']:7.2f})   retried {m['retried']} of "
              f"{args.genomes}")
    ratio = lambda key: ms["gecco2022"][key] / ms["physical"][key]
    print(f"gecco2022 / physical: {ratio('ms_per_eval'):.3f} (best rounds), {ratio('median_ms_per_eval'):.3f} (medians)")


if __name__ == "__main__":
    main()
