"""Fig. 5 and Fig. 6 of the paper for one material: the design (AND at w1, XOR at w2, each tone alone)
and the half adder (both tones superposed).

    python experiments/plot_design.py (--genome BITS | --front runs/X/front.json [--choose product|min])
                                      [--preset physical]
                                      [--dtype float64] [--set FIELD=VALUE ...] [--out runs/figures]

With --front, the material is taken from a search's final front: by default the one with the largest
product of its objectives (the balanced choice, like the paper's magenta square), with `--choose min`
the one whose smaller objective is largest (the best half adder of a contrast search). Writes `design.png` (Fig. 5),
`half_adder.png` (Fig. 6) and `design.json` (the objectives and the half-adder report drawn).
"""

import argparse
import json
import pathlib
import sys

import numpy as np

import jaxgran

jaxgran.configure()  # float64, JAXGRAN_CPU_DEVICES or one CPU device per core: before JAX starts
from jaxgran import materials, plot  # noqa: E402
from jaxgran.scene import parse_assignments  # noqa: E402
from jaxgran.search.runs import run_folder  # noqa: E402


def chosen(front: list, rule: str) -> dict:
    """The front member with the largest product of its objectives, or the largest smallest one."""
    values = lambda d: [v for k, v in d.items() if k not in ("run", "genome")]
    return max(front, key=lambda d: float(np.prod(values(d)) if rule == "product" else min(values(d))))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    which = parser.add_mutually_exclusive_group(required=True)
    which.add_argument("--genome")
    which.add_argument("--front", type=pathlib.Path)
    parser.add_argument("--choose", default="product", choices=["product", "min"],
                        help="with --front: the largest product of the objectives, or the largest smallest one")
    parser.add_argument("--preset", default="physical", choices=sorted(jaxgran.PRESETS))
    parser.add_argument("--dtype", default=None, choices=["float64", "float32"],
                        help="float type (default: the preset's, float32 in fast and float64 otherwise)")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE")
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/figures"))
    args = parser.parse_args()
    try:
        scene = jaxgran.preset(args.preset, dtype=args.dtype)
        scene = scene.replace(**parse_assignments(scene, args.set))
        genome = args.genome or chosen(json.loads(args.front.read_text()), args.choose)["genome"]
        materials.validate(genome, scene)
    except (ValueError, OSError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    result = {"design": plot.design(genome, scene, args.out / "design.png"),
              "half_adder": plot.adder(genome, scene, args.out / "half_adder.png")}
    run_folder.write_json(args.out / "design.json", result)
    print(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
