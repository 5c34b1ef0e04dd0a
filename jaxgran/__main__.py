"""Command line.

    python -m jaxgran evaluate GENOME... [--preset P] [--dtype D] [--sheet ROWSxCOLS] [--set F=V ...]
                               [--replicas R] [--jitter E] [--seed S] [--json]
    python -m jaxgran half-adder GENOME... [--preset P] [--dtype D] [--sheet ROWSxCOLS] [--set F=V ...]
                                 [--drive superposed|sequential] [--replicas R] [--jitter E] [--seed S] [--json]

Every driven case runs R times (default 4; 1 in gecco2022, the paper's protocol): replica 0 from the
relaxed state, the others jittered by E disk diameters (docs/chaos.md). Reported values are replica
means with their standard errors; a case whose replicas disagree beyond the jitter is marked chaotic.

Bad input exits with status 2 and one line on stderr, nothing on stdout.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from jaxgran import config
from jaxgran.measurement import CASES, DRIVEN
from jaxgran.scene import DTYPES, PRESETS, Scene, parse_assignments, preset, sheet_fields


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise ValueError(message)


def _sheet(text: str) -> dict:
    """`ROWSxCOLS` -> the Scene fields of that sheet (`scene.sheet_fields`)."""
    rows, _, cols = text.lower().partition("x")
    if not (rows.isdigit() and cols.isdigit()):
        raise ValueError(f"--sheet expects ROWSxCOLS (e.g. 20x24), got {text!r}")
    return sheet_fields(int(rows), int(cols))


def _scene(args) -> Scene:
    scene = preset(args.preset, dtype=args.dtype, **(_sheet(args.sheet) if args.sheet else {}))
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
    per_case = lambda values, i, kind: {format(w, "g"): {case: kind(values[i, f, c]) for c, case in enumerate(DRIVEN)}
                                        for f, w in enumerate(scene.frequencies)}
    for i, bits in enumerate(result.genomes):
        records.append({
            "genome": "".join(str(int(b)) for b in bits),
            "andness": float(result.andness[i]),
            "xorness": float(result.xorness[i]),
            "andness_sem": float(result.andness_sem[i]),
            "xorness_sem": float(result.xorness_sem[i]),
            "replicas": int(result.replicas),
            "gains": per_case(result.gains, i, float),
            "gains_std": per_case(result.gains_std, i, float),
            "chaotic": None if result.chaotic is None else per_case(result.chaotic, i, bool),
            "band_gap": {"start": float(result.band_gap.start[i]), "end": float(result.band_gap.end[i]),
                         "width": float(result.band_gap.width[i])},
            "relaxation": {"converged": bool(result.relaxation.converged[i]),
                           "steps": int(result.relaxation.steps[i]),
                           "residual": float(result.relaxation.residual[i])},
            "stable": bool(result.stable[i]),
            "finite": bool(result.finite[i]),
            "resolved": bool(result.resolved[i]),
            "exact_fallback": bool(result.exact_fallback[i]),
            "valid": bool(result.valid[i]),
        })
    return records


def _with_error(value: float, sem: float) -> str:
    """`value ± sem` (just the value where the sem is unknown: one replica)."""
    return f"{value:9.5f}" + (f" ± {sem:<8.2g}" if math.isfinite(sem) else " " * 11)


def _table(records: list[dict], scene: Scene) -> str:
    w1, w2 = (format(w, "g") for w in (scene.frequencies[0], scene.frequencies[-1]))
    head = (f"{'genome':<{scene.n_disks}}  {'AND@' + w1:>20} {'XOR@' + w2:>20}  {'gap start':>9} {'gap end':>9}  "
            "FIRE, chaotic cases")
    lines = [f"replicas per driven case: {records[0]['replicas']} (value ± standard error)", head, "-" * len(head)]
    for r in records:
        fire = f"{r['relaxation']['steps']} steps" + ("" if r["relaxation"]["converged"] else " NOT CONVERGED")
        chaotic = [f"{case}@{w}" for w, cases in (r["chaotic"] or {}).items() for case, c in cases.items() if c]
        lines.append(f"{r['genome']}  {_with_error(r['andness'], r['andness_sem'])} "
                     f"{_with_error(r['xorness'], r['xorness_sem'])}  "
                     f"{r['band_gap']['start']:9.4f} {r['band_gap']['end']:9.4f}  {fire}"
                     + (f", chaotic: {' '.join(chaotic)}" if chaotic else "")
                     + ("" if r["finite"] else "  BLEW UP"))
    return "\n".join(lines)


def _half_adder_table(records: list[dict]) -> str:
    width = len(records[0]["genome"])
    head = (f"{'genome':<{width}}  {'carry 00/01/10/11 (x1e-3)':>27} {'C':>6}  {'sum 00/01/10/11 (x1e-3)':>27} "
            f"{'S':>6}")
    lines = [head, "-" * len(head)]
    for r in records:
        out = lambda d: " ".join(f"{1e3 * d[c]:6.3f}" for c in CASES)
        lines.append(f"{r['genome']:<{width}}  {out(r['carry']):>27} {r['carry_contrast']:6.2f}  {out(r['sum']):>27} "
                     f"{r['sum_contrast']:6.2f}" + ("" if r["valid"] else "  INVALID"))
    lines.append(f"replica means over {records[0]['replicas']} replicas; worst-replica contrasts (C, S): "
                 + ", ".join(f"{r['carry_contrast_worst']:.2f}/{r['sum_contrast_worst']:.2f}" for r in records))
    return "\n".join(lines)


def main(argv=None) -> int:
    config.configure()  # float64, and JAXGRAN_CPU_DEVICES or one CPU device per core
    script = not sys.argv[0].endswith("__main__.py")  # the `jaxgran` console script, or `python -m jaxgran`
    parser = _Parser(prog="jaxgran" if script else "python -m jaxgran", description=__doc__,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    ev = sub.add_parser("evaluate", help="relax, drive and measure genomes (AND-ness, XOR-ness, gains)")
    ha = sub.add_parser("half-adder", help="carry (AND at w1) and sum (XOR at w2) outputs of all four cases")
    ha.add_argument("--drive", default="superposed", choices=("superposed", "sequential"))
    for p in (ev, ha):
        p.add_argument("genomes", nargs="+", metavar="GENOME", help="bit strings, 1 = stiff disk")
        p.add_argument("--preset", default="physical", choices=sorted(PRESETS))
        p.add_argument("--dtype", default=None, choices=DTYPES,
                       help="float type (default: the preset's, float32 in fast and float64 otherwise)")
        p.add_argument("--sheet", default=None, metavar="ROWSxCOLS",
                       help="a larger sheet, ports placed by the paper's rule (genomes of ROWS*COLS bits)")
        p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                       help="change a Scene field (tuples comma-separated, 'none' for None)")
        p.add_argument("--replicas", type=int, default=None,
                       help="runs per driven case (default 4; 1 in gecco2022, the paper's protocol)")
        p.add_argument("--jitter", type=float, default=None,
                       help="replica jitter in disk diameters (default 1e-10 in float64, 1e-6 in float32)")
        p.add_argument("--seed", type=int, default=0, help="seeds the replica jitter")
        p.add_argument("--json", action="store_true", help="print one JSON list, one object per genome")
    try:
        args = parser.parse_args(argv)
        scene = _scene(args)
        from jaxgran.evaluation import as_genomes, check_memory, evaluate, replica_settings

        check_memory(scene, len(as_genomes(args.genomes, scene)))
        replicas, jitter = replica_settings(scene, args.replicas, args.jitter)
        measured_with = dict(replicas=replicas, jitter=jitter, seed=args.seed)
        if args.command == "half-adder" and len(scene.frequencies) != 2:
            raise ValueError(f"a half adder reads two frequencies (carry, sum), got {scene.frequencies}")
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    if args.command == "half-adder":
        from jaxgran import multifunction

        records = multifunction.half_adder(multifunction.respond(args.genomes, scene, drive=args.drive,
                                                                 **measured_with))
        print(_json(records) if args.json else _half_adder_table(records))
        return 0
    records = _records(evaluate(args.genomes, scene, **measured_with), scene)
    print(_json(records) if args.json else _table(records, scene))
    return 0


if __name__ == "__main__":
    sys.exit(main())
