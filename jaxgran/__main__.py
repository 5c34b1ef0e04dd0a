"""Command line.

    python -m jaxgran evaluate GENOME... [--preset P] [--dtype D] [--set F=V ...] [--json]
    python -m jaxgran half-adder GENOME... [--preset P] [--dtype D] [--set F=V ...]
                                 [--drive superposed|sequential] [--json]

Bad input exits with status 2 and one line on stderr, nothing on stdout.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from jaxgran import gates
from jaxgran.scene import DTYPES, PRESETS, Scene, parse_assignments, preset


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise ValueError(message)


def _scene(args) -> Scene:
    scene = preset(args.preset, dtype=args.dtype)
    return scene.replace(**parse_assignments(scene, args.set))


def _json(records) -> str:
    """Strict JSON: JSON has no NaN or infinity, so a non-finite number (the measurements of an invalid
    genome, whose record says `"valid": false`) is written as null."""
    def finite(x):
        if isinstance(x, dict):
            return {k: finite(v) for k, v in x.items()}
        if isinstance(x, list):
            return [finite(v) for v in x]
        return None if isinstance(x, float) and not math.isfinite(x) else x

    return json.dumps(finite(records), indent=1, allow_nan=False)


def _records(result, scene: Scene) -> list[dict]:
    records = []
    for i, bits in enumerate(result.genomes):
        gains = {format(w, "g"): {case: float(result.gains[i, f, c]) for c, case in enumerate(gates.CASES)}
                 for f, w in enumerate(scene.frequencies)}
        records.append({
            "genome": "".join(str(int(b)) for b in bits),
            "andness": float(result.andness[i]),
            "xorness": float(result.xorness[i]),
            "gains": gains,
            "band_gap": {"start": float(result.band_gap.start[i]), "end": float(result.band_gap.end[i]),
                         "width": float(result.band_gap.width[i])},
            "relaxation": {"converged": bool(result.relaxation.converged[i]),
                           "steps": int(result.relaxation.steps[i]),
                           "residual": float(result.relaxation.residual[i])},
            "finite": bool(result.finite[i]),
            "exact_fallback": bool(result.exact_fallback[i]),
            "valid": bool(result.valid[i]),
        })
    return records


def _table(records: list[dict], scene: Scene) -> str:
    w1, w2 = (format(w, "g") for w in (scene.frequencies[0], scene.frequencies[-1]))
    head = f"{'genome':<{scene.n_disks}}  {'AND@' + w1:>9} {'XOR@' + w2:>9}  {'gap start':>9} {'gap end':>9}  FIRE"
    lines = [head, "-" * len(head)]
    for r in records:
        fire = f"{r['relaxation']['steps']} steps" + ("" if r["relaxation"]["converged"] else " NOT CONVERGED")
        lines.append(f"{r['genome']}  {r['andness']:9.5f} {r['xorness']:9.5f}  "
                     f"{r['band_gap']['start']:9.4f} {r['band_gap']['end']:9.4f}  {fire}"
                     + ("" if r["finite"] else "  BLEW UP"))
    return "\n".join(lines)


def _half_adder_table(records: list[dict]) -> str:
    head = (f"{'genome':<30}  {'carry 00/01/10/11 (x1e-3)':>27} {'C':>6}  {'sum 00/01/10/11 (x1e-3)':>27} "
            f"{'S':>6}")
    lines = [head, "-" * len(head)]
    cases = ("00", "01", "10", "11")
    for r in records:
        out = lambda d: " ".join(f"{1e3 * d[c]:6.3f}" for c in cases)
        lines.append(f"{r['genome']:<30}  {out(r['carry']):>27} {r['carry_contrast']:6.2f}  {out(r['sum']):>27} "
                     f"{r['sum_contrast']:6.2f}" + ("" if r["valid"] else "  INVALID"))
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = _Parser(prog="python -m jaxgran", description=__doc__,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    ev = sub.add_parser("evaluate", help="relax, drive and measure genomes (AND-ness, XOR-ness, gains)")
    ha = sub.add_parser("half-adder", help="carry (AND at w1) and sum (XOR at w2) outputs of all four cases")
    ha.add_argument("--drive", default="superposed", choices=("superposed", "sequential"))
    for p in (ev, ha):
        p.add_argument("genomes", nargs="+", metavar="GENOME", help="bit strings, 1 = stiff disk")
        p.add_argument("--preset", default="physical", choices=sorted(PRESETS))
        p.add_argument("--dtype", default="float64", choices=DTYPES)
        p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                       help="change a Scene field (tuples comma-separated, 'none' for None)")
        p.add_argument("--json", action="store_true", help="print one JSON list, one object per genome")
    try:
        args = parser.parse_args(argv)
        scene = _scene(args)
        from jaxgran.evaluation import as_genomes, evaluate

        as_genomes(args.genomes, scene)
        if args.command == "half-adder" and len(scene.frequencies) != 2:
            raise ValueError(f"a half adder reads two frequencies (carry, sum), got {scene.frequencies}")
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    if args.command == "half-adder":
        from jaxgran import multifunction

        records = multifunction.half_adder(multifunction.respond(args.genomes, scene, drive=args.drive))
        print(_json(records) if args.json else _half_adder_table(records))
        return 0
    records = _records(evaluate(args.genomes, scene), scene)
    print(_json(records) if args.json else _table(records, scene))
    return 0


if __name__ == "__main__":
    sys.exit(main())
