"""Command line.

    python -m jaxgran evaluate GENOME... [--preset P] [--dtype D] [--sheet ROWSxCOLS] [--set F=V ...]
                               [--replicas R] [--jitter E] [--seed S] [--chaos replicas|tangent] [--json]
    python -m jaxgran evaluate --preset gecco2023|cgm2024 --stiffness K1,...,KN [--stiffness ...]
                               [--inputs I,J,... ...] [--gate NAND] [--replicas R] [--json]
    python -m jaxgran half-adder GENOME... [--preset P] [--dtype D] [--sheet ROWSxCOLS] [--set F=V ...]
                                 [--drive superposed|sequential] [--replicas R] [--jitter E] [--seed S] [--json]

Every driven case runs R times (default 4; 1 in gecco2022, the paper's protocol): replica 0 from the
relaxed state, the others jittered by E disk diameters (docs/chaos.md). Reported values are replica
means with their standard errors; a case whose replicas disagree beyond the jitter is marked chaotic
(`--chaos tangent`: a case whose one tangent run predicts that they would, docs/tangent.md).

A material is a binary GENOME (the scene's ports), or a --stiffness list (one per disk, in
[k_soft, k_stiff]) with its --inputs, as many disks as the scene has inputs (given once for all, or
once per --stiffness; default the scene's). On a scene of n > 2 inputs (--set input_disks=I,J,K) the
AND-ness and XOR-ness are those of ANDn and XORn. With source disks (gecco2023) every case is measured,
and each record gives the gate errors of --gate (default NAND on two inputs; on n inputs an n-input gate,
e.g. XOR3, and none by default) at every frequency: `mean_error` and `worst_error` (gains rounded to 2
decimals, as the authors do), each the mean over the replicas with its standard error.

Bad input exits with status 2 and one line on stderr, nothing on stdout.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from jaxgran import config
from jaxgran.cli import parse_assignments
from jaxgran.measurement import arity, chaotic_cases, gate_error_stats, measured_cases, paper_gates
from jaxgran.scene import DTYPES, PRESETS, Scene, preset, sheet_fields


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise ValueError(message)


def _sheet(text: str, lattice: str) -> dict:
    """`ROWSxCOLS` -> the Scene fields of that sheet on a `lattice` (`scene.sheet_fields`)."""
    rows, _, cols = text.lower().partition("x")
    if not (rows.isdigit() and cols.isdigit()):
        raise ValueError(f"--sheet expects ROWSxCOLS (e.g. 20x24), got {text!r}")
    return sheet_fields(int(rows), int(cols), lattice)


def _scene(args) -> Scene:
    scene = preset(args.preset, dtype=args.dtype)
    scene = scene.replace(**_sheet(args.sheet, scene.lattice)) if args.sheet else scene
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


def _numbers(text: str, kind, name: str) -> list:
    try:
        return [kind(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"{name} expects comma-separated {kind.__name__}s, got {text!r}") from None


def _population(args, scene: Scene):
    """The validated `Materials` of the binary GENOMEs (their bits kept), or of --stiffness and --inputs."""
    from jaxgran import materials

    if args.stiffness:
        if args.genomes:
            raise ValueError("give GENOMEs or --stiffness, not both")
        k = [_numbers(t, float, "--stiffness") for t in args.stiffness]
        inputs = [_numbers(t, int, "--inputs") for t in args.inputs] or [list(scene.input_disks)]
        if len(inputs) not in (1, len(k)):
            raise ValueError(f"--inputs must be given once, or once per --stiffness ({len(k)}), got {len(inputs)}")
        if any(len(row) != scene.n_disks for row in k):
            raise ValueError(f"--stiffness takes {scene.n_disks} values (one per disk), got "
                             f"{sorted({len(row) for row in k})}")
        n = len(scene.input_disks)
        if any(len(i) != n for i in inputs):
            raise ValueError(f"--inputs takes {n} disks (the scene's inputs are {scene.input_disks}), got "
                             f"{sorted({len(i) for i in inputs})}")
        return materials.validate(materials.Materials(k, inputs * (len(k) // len(inputs))), scene)
    if args.inputs:
        raise ValueError("--inputs goes with --stiffness (a binary GENOME uses the scene's ports)")
    if not args.genomes:
        raise ValueError("give at least one GENOME, or --stiffness")
    return materials.validate(args.genomes, scene)


def _gate(gate: str | None, scene: Scene) -> str | None:
    """The gate whose errors `evaluate` reports: --gate, of as many inputs as the scene has (NAND when
    not given, on two inputs; none on more), where source disks measure every case; else None."""
    n = len(scene.input_disks)
    if not scene.source_disks:
        if gate is not None:
            raise ValueError("--gate needs every case measured, which source disks do (--preset gecco2023); "
                             "this scene has none")
        return None
    if gate is None:
        return "NAND" if n == 2 else None
    if arity(gate) != n:
        raise ValueError(f"--gate {gate} has {arity(gate)} inputs, the scene {n} (input_disks "
                         f"{scene.input_disks}): give a gate of {n} inputs")
    return gate


def _records(result, scene: Scene, gate: str | None) -> list[dict]:
    """One record per material; with `gate` (`_gate`), its errors at every frequency."""
    records = []
    cases = measured_cases(scene)
    per_case = lambda values, i, kind: {format(w, "g"): {case: kind(values[i, f, c]) for c, case in enumerate(cases)}
                                        for f, w in enumerate(scene.frequencies)}
    per_w = lambda values, i: {format(w, "g"): float(values[i, f]) for f, w in enumerate(scene.frequencies)}
    errors = None if gate is None else gate_error_stats(result.replica_gains, gate)
    for i in range(len(result.materials.stiffness)):
        k, inputs = result.materials.stiffness[i], result.materials.inputs[i]
        named = ({"genome": "".join(str(int(b)) for b in result.genomes[i])} if result.genomes is not None else
                 {"stiffness": [float(v) for v in k], "inputs": [int(v) for v in inputs]})
        if errors is not None:
            named.update({"gate": gate, "mean_error": per_w(errors.mean, i), "mean_error_sem": per_w(errors.mean_sem, i),
                          "worst_error": per_w(errors.worst, i), "worst_error_sem": per_w(errors.worst_sem, i)})
        records.append({
            **named,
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
            "retried": bool(result.retried[i]),
            "valid": bool(result.valid[i]),
        })
    return records


def _with_error(value: float, sem: float) -> str:
    """`value ± sem` (just the value where the sem is unknown: one replica)."""
    return f"{value:9.5f}" + (f" ± {sem:<8.2g}" if math.isfinite(sem) else " " * 11)


def _error_table(records: list[dict], scene: Scene) -> str:
    ws = [format(w, "g") for w in scene.frequencies]
    head = "  ".join(f"{'mean error@' + w:>20} {'worst error@' + w:>20}" for w in ws) + "  inputs  stiffness"
    lines = [f"{records[0]['gate']} errors over {records[0]['replicas']} replicas (value ± standard error)", head,
             "-" * len(head)]
    for r in records:
        errors = "  ".join(f"{_with_error(r['mean_error'][w], r['mean_error_sem'][w]):>20} "
                           f"{_with_error(r['worst_error'][w], r['worst_error_sem'][w]):>20}" for w in ws)
        named = r.get("genome") or ",".join(f"{v:g}" for v in r["stiffness"])
        ports = ",".join(map(str, r.get("inputs", scene.input_disks)))
        lines.append(f"{errors}  {ports:>6}  {named}" + ("" if r["valid"] else "  INVALID"))
    return "\n".join(lines)


def _table(records: list[dict], scene: Scene) -> str:
    if "mean_error" in records[0]:
        return _error_table(records, scene)
    w1, w2 = (format(w, "g") for w in (scene.frequencies[0], scene.frequencies[-1]))
    gate_and, gate_xor = paper_gates(len(scene.input_disks))  # what evaluate's AND-ness and XOR-ness measure
    head = (f"{'genome':<{scene.n_disks}}  {gate_and + '@' + w1:>20} {gate_xor + '@' + w2:>20}  "
            f"{'gap start':>9} {'gap end':>9}  "
            "relaxation, chaotic cases")
    lines = [f"replicas per driven case: {records[0]['replicas']} (value ± standard error)", head, "-" * len(head)]
    for r in records:
        fire = f"{r['relaxation']['steps']} steps" + ("" if r["relaxation"]["converged"] else " NOT CONVERGED")
        chaotic = chaotic_cases(r["chaotic"] and [list(c.values()) for c in r["chaotic"].values()],
                                scene.frequencies)
        named = r.get("genome") or f"k={','.join(f'{v:g}' for v in r['stiffness'])} in={r['inputs']}"
        lines.append(f"{named}  {_with_error(r['andness'], r['andness_sem'])} "
                     f"{_with_error(r['xorness'], r['xorness_sem'])}  "
                     f"{r['band_gap']['start']:9.4f} {r['band_gap']['end']:9.4f}  {fire}"
                     + (f", chaotic: {' '.join(chaotic)}" if chaotic else "")
                     + ("" if r["finite"] else "  BLEW UP"))
    return "\n".join(lines)


def _half_adder_table(records: list[dict]) -> str:
    width = len(records[0]["genome"])
    every = list(records[0]["carry"])  # the cases, 00/01/10/11 for a half adder
    cols = 7 * len(every) - 1
    head = (f"{'genome':<{width}}  {'carry ' + '/'.join(every) + ' (x1e-3)':>{cols}} {'C':>6}  "
            f"{'sum ' + '/'.join(every) + ' (x1e-3)':>{cols}} {'S':>6}")
    lines = [head, "-" * len(head)]
    for r in records:
        out = lambda d: " ".join(f"{1e3 * d[c]:6.3f}" for c in every)
        lines.append(f"{r['genome']:<{width}}  {out(r['carry']):>{cols}} {r['carry_contrast']:6.2f}  "
                     f"{out(r['sum']):>{cols}} {r['sum_contrast']:6.2f}" + ("" if r["valid"] else "  INVALID"))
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
    ha = sub.add_parser("half-adder", help="carry (AND at w1) and sum (XOR at w2) outputs of all four cases; of "
                        "three inputs (--set input_disks=A,B,C) the full adder: carry MAJ3, sum XOR3, eight cases")
    ha.add_argument("--drive", default="superposed", choices=("superposed", "sequential"))
    ev.add_argument("--stiffness", action="append", default=[], metavar="K1,...,KN",
                    help="a material's stiffness per disk (repeat for more materials)")
    ev.add_argument("--inputs", action="append", default=[], metavar="I,J,...",
                    help="its input disks, as many as the scene's (once for all, or once per --stiffness)")
    ev.add_argument("--chaos", default="replicas", choices=("replicas", "tangent"),
                    help="flag chaotic cases by the replicas' spread, or by one tangent run per case (docs/tangent.md)")
    ev.add_argument("--gate", default=None,
                    help="the gate whose errors are reported with source disks (default NAND on two inputs)")
    ha.set_defaults(stiffness=[], inputs=[])
    for p in (ev, ha):
        p.add_argument("genomes", nargs="*", metavar="GENOME",
                       help="bit strings, 1 = stiff disk (a heavy one under --preset evoapps2022_mass)")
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
        from jaxgran.evaluation import check_memory, evaluate, replica_settings

        population = _population(args, scene)
        check_memory(scene, len(population.stiffness))
        gate = _gate(args.gate, scene) if args.command == "evaluate" else None
        replicas, jitter = replica_settings(scene, args.replicas, args.jitter, args.seed)
        measured_with = dict(replicas=replicas, jitter=jitter, seed=args.seed)
        if args.command == "half-adder" and len(scene.frequencies) != 2:
            raise ValueError(f"a half adder reads two frequencies (carry, sum), got {scene.frequencies}")
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    if args.command == "half-adder":
        from jaxgran import multifunction

        records = multifunction.adder(multifunction.respond(population, scene, drive=args.drive, **measured_with))
        print(_json(records) if args.json else _half_adder_table(records))
        return 0
    records = _records(evaluate(population, scene, chaos=args.chaos, **measured_with), scene, gate)
    print(_json(records) if args.json else _table(records, scene))
    return 0


if __name__ == "__main__":
    sys.exit(main())
