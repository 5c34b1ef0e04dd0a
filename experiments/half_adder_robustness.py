"""Does a half adder survive numerical and physical perturbations? Its carry and sum contrasts under
the superposed drive, re-measured with settings that should not matter (FIRE tolerance, time step,
float type) and one that might (amplitude +5%), and under the sequential drive.

    python experiments/half_adder_robustness.py GENOME... [--json]

A design whose contrast collapses under `dt/2` or float32 relies on the sensitivity of the driven runs
(README, "Performance and accuracy"), not on a property a built material would keep.
"""

import argparse
import json

import jaxgran
from jaxgran import multifunction


def variants():
    ref = jaxgran.physical()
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
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    table = {}
    for name, (scene, drive) in variants().items():
        reports = multifunction.half_adder(multifunction.respond(args.genomes, scene, drive=drive))
        table[name] = [(r["carry_contrast"], r["sum_contrast"]) for r in reports]
    if args.json:
        print(json.dumps({"genomes": args.genomes, "contrasts": table}, indent=1))
        return
    print("| setting | " + " | ".join(f"`{g}` carry / sum" for g in args.genomes) + " |")
    print("|---|" + "---|" * len(args.genomes))
    for name, row in table.items():
        print(f"| {name} | " + " | ".join(f"{c:.2f} / {s:.2f}" for c, s in row) + " |")


if __name__ == "__main__":
    main()
