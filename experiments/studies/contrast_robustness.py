"""Does a multi-function material survive numerical and physical perturbations? Its contrasts under
the superposed drive (default: the half adder, AND at 7 and XOR at 10), re-measured with settings that
should not matter (FIRE tolerance, time step, float type) and one that might (amplitude +5%), and
under the sequential drive.

    python experiments/studies/contrast_robustness.py GENOME... [--functions AND XOR] [--frequencies 7 10] [--json]

A design whose contrast collapses under `dt/2` or float32 relies on the sensitivity of the driven runs
(README, "Performance and accuracy"), not on a property a built material would keep.
"""

import argparse
import json

import jaxgran

jaxgran.configure()  # float64, JAXGRAN_CPU_DEVICES or one CPU device per core: before JAX starts
from jaxgran import measurement, multifunction  # noqa: E402


def variants(frequencies):
    ref = jaxgran.physical(frequencies=tuple(frequencies))
    return {
        "default": (ref, "superposed"),
        "FIRE tolerance x1e3": (ref.replace(fire_tolerance=1e3 * ref.fire_tol), "superposed"),
        "dt / 2 (same time)": (ref.replace(dt=ref.time_step / 2, steps=2 * ref.steps,
                                           record_start=2 * ref.record_start), "superposed"),
        "float32": (ref.replace(dtype="float32"), "superposed"),
        "amplitude x1.05": (ref.replace(amplitude=1.05 * ref.amplitude), "superposed"),
        "sequential drive": (ref, "sequential"),
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("genomes", nargs="+")
    parser.add_argument("--functions", nargs="+", default=["AND", "XOR"])
    parser.add_argument("--frequencies", nargs="+", type=float, default=[7.0, 10.0])
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    table = {}
    for name, (scene, drive) in variants(args.frequencies).items():
        out = multifunction.respond(args.genomes, scene, drive=drive).outputs
        table[name] = [[float(measurement.contrast(o[i], g)) for i, g in enumerate(args.functions)] for o in out]
    if args.json:
        print(json.dumps({"genomes": args.genomes, "functions": args.functions, "contrasts": table}, indent=1))
        return
    names = " / ".join(f"{g}@{w:g}" for g, w in zip(args.functions, args.frequencies))
    print("| setting | " + " | ".join(f"`{g}` {names}" for g in args.genomes) + " |")
    print("|---|" + "---|" * len(args.genomes))
    for name, row in table.items():
        print(f"| {name} | " + " | ".join(" / ".join(f"{c:.2f}" for c in cs) for cs in row) + " |")


if __name__ == "__main__":
    main()
