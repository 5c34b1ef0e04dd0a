"""Fig. 5 and Fig. 6 of the paper for one material: the design (AND at w1, XOR at w2, each tone alone)
and the half adder (both tones superposed); of a scene of three inputs (`--set input_disks=1,3,5`), the
full adder alone (carry MAJ3 at w1, sum XOR3 at w2, all 8 cases).

    python experiments/paper/plot_design.py (--genome BITS | --front runs/X/front.json [--choose product|min])
                                      [--preset physical] [--replicas 16] [--adder-replicas 32]
                                      [--dtype float64] [--set FIELD=VALUE ...] [--out runs/figures]

With --front, the material is taken from a search's final front (an NSGA-II run's or a random search's):
by default the one with the largest product of its objectives (the balanced choice, like the paper's
magenta square), with `--choose min` the one whose smaller objective is largest (the best half adder of
a contrast search). The material is measured as the paper's design part measures its chosen one
(`paper.measure`: `--replicas` fresh replicas for AND-ness and XOR-ness, `--adder-replicas` for the
adder's contrasts) and its signals simulated once (`plot.signals`); the figures draw those records.
Writes `design.png` (Fig. 5), `half_adder.png` (Fig. 6; `full_adder.png` of three inputs), `signals.npz`
and `design.json` (the confirmed values the figures give).
"""

import argparse
import json
import pathlib
import sys

import numpy as np

import jaxgran

jaxgran.configure()  # float64, JAXGRAN_CPU_DEVICES or one CPU device per core: before JAX starts
from jaxgran import materials, multifunction, plot  # noqa: E402
from jaxgran.cli import parse_assignments  # noqa: E402
from jaxgran.search import confirm  # noqa: E402
from jaxgran.search.runs import paper, run_folder  # noqa: E402


RANDOM_FRONT = ("andness", "xorness")  # a random search's objectives where its summary does not name them


def front_objectives(front: pathlib.Path) -> list[str] | None:
    """The objectives a random search's `summary.json` beside `front` names (`objectives`; None where
    there is no summary or it names none: one written before summaries named them, in `RANDOM_FRONT`)."""
    summary = front.parent / "summary.json"
    return json.loads(summary.read_text()).get("objectives") if summary.exists() else None


def objectives(member: dict, random=None) -> list[str]:
    """The objectives of a `front.json` member: a search's, the keys with a `_sem` beside them; a random
    search's (single draws, a `sample` index, no `_sem`), `random` (`front_objectives`) or `RANDOM_FRONT`."""
    return [k for k in member if f"{k}_sem" in member] or (list(random or RANDOM_FRONT) if "sample" in member else [])


def chosen(front: list, rule: str, random=None) -> dict:
    """The member of a search's `front.json` with the largest product of its objectives (`objectives`;
    `random`: a random search's, `front_objectives`), or the largest smallest one: the confirmed values
    where the front was confirmed. A member invalid in the search (a null search value) is left out; a
    member with an invalid (null) confirmed value comes last."""
    def names(d):
        found = objectives(d, random)
        if not found:
            raise ValueError(f"a front.json member names no objective (keys {sorted(d)})")
        return found

    def score(d):
        shown = d.get("confirmed", d)
        values = [shown[k] for k in names(d)]
        if any(v is None for v in values):
            return -np.inf
        return float(np.prod(values) if rule == "product" else min(values))
    searched = [d for d in front if all(d[k] is not None for k in names(d))]
    if not searched:
        raise ValueError(f"no member of the front is valid in the search (all {len(front)} hold a null value)")
    return max(searched, key=score)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    which = parser.add_mutually_exclusive_group(required=True)
    which.add_argument("--genome")
    which.add_argument("--front", type=pathlib.Path)
    parser.add_argument("--choose", default="product", choices=["product", "min"],
                        help="with --front: the largest product of the objectives, or the largest smallest one")
    parser.add_argument("--preset", default="physical", choices=sorted(jaxgran.PRESETS))
    parser.add_argument("--replicas", type=int, default=paper.DESIGN_REPLICAS,
                        help="fresh replicas of AND-ness and XOR-ness (>= 2)")
    parser.add_argument("--adder-replicas", type=int, default=paper.HALF_ADDER_REPLICAS,
                        help="fresh replicas of the adder's contrasts (>= 2)")
    parser.add_argument("--dtype", default=None, choices=["float64", "float32"],
                        help="float type (default: the preset's, float32 in fast and float64 otherwise)")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE")
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/figures"))
    args = parser.parse_args()
    try:
        scene = jaxgran.preset(args.preset, dtype=args.dtype)
        scene = scene.replace(**parse_assignments(scene, args.set))
        genome = args.genome or chosen(json.loads(args.front.read_text()), args.choose,
                                       front_objectives(args.front))["genome"]
        materials.validate(genome, scene)
        if len(scene.input_disks) not in multifunction.ADDERS:
            raise ValueError(f"Scene.input_disks must be 2 (half adder) or 3 (full adder) disks, got {scene.input_disks}")
        for name in ("replicas", "adder_replicas"):
            if getattr(args, name) < 2:
                raise ValueError(f"--{name.replace('_', '-')} must be >= 2 (a standard error), got {getattr(args, name)}")
    except (ValueError, OSError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    adder = "half_adder" if len(scene.input_disks) == 2 else "full_adder"
    result = paper.measure(genome, scene, args.replicas, args.adder_replicas, confirm.SEED_OFFSET, ("superposed",))
    signals = plot.signals(genome, scene)
    run_folder.write_atomic(args.out / "signals.npz", lambda file: np.savez_compressed(file, **signals))
    if adder == "half_adder":
        plot.design(genome, scene, signals, result["confirmed"], args.out / "design.png")
    plot.adder(genome, scene, signals, result[f"{adder}_superposed"], args.out / f"{adder}.png")
    run_folder.write_json(args.out / "design.json", {"genome": genome, **result})
    print(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
