"""The paper's NSGA-II experiment (docs/protocol.md, section 8), checkpointed, resumable, and confirmed.

    python experiments/paper/run_nsga2.py [--population 50] [--generations 250] [--runs 5] [--seed 0]
                                    [--preset physical|gecco2022|fast|gecco2023|evoapps2022_mass|...]
                                    [--dtype float64|float32]
                                    [--crossover 0.2] [--bit-flip 0.05] [--distinct] [--set FIELD=VALUE ...]
                                    [--functions AND XOR] [--measure gain|contrast]
                                    [--replicas 1] [--max-replicas 1] [--objective mean|lcb] [--lcb-level 0.975]
                                    [--budget REPLICA_RUNS] [--wall-budget SECONDS] [--confirm 16] [--confirm-seed S]
                                    [--confirm-adaptive spread|tangent]
                                    [--out runs/nsga2-...]

--functions names one gate per drive frequency (`--set frequencies=7,10,13` for three; one,
`--functions AND`, on the evoapps2022 presets, which drive one: the default two are refused there);
--measure gain is the paper's gain ratio (one tone at a time), contrast the output contrast under the
superposed drive (the half adder: `--functions AND XOR --measure contrast`).

The search (docs/search.md): each new material is measured with --replicas replicas (default 1, the
paper's protocol). With --max-replicas above --replicas, survival is guarded: an entrant about to
demote a member of the first front is measured again (its replicas doubled, up to --max-replicas) while
it is measured once or chaotic, and the selection is made again. --objective lcb selects on the lower
confidence bound at --lcb-level. --budget stops at that many replica-runs (one replica-run: one material
measured once), so that protocols compare at equal simulation cost; --wall-budget stops before a
generation that would end past that many seconds of the generations' wall time (at the last one's cost),
so that methods compare at equal wall time.

At the end every final-front material is measured again with --confirm fresh replicas (seed
--confirm-seed, default seed + 10000; replica 0 excluded): `front.json` gives both values, and
`summary.json` both hypervolumes. --confirm-adaptive gives all of them only to the designs that need
them, 2 to the others: those regular on 2 replicas (`spread`), or on one tangent run per case
(`tangent`; not with --measure contrast); each record says its replicas (docs/chaos.md).

Re-running the same command on the same --out resumes; a larger --generations, --budget or --wall-budget
extends a finished run. A replica already simulated in the run is never simulated again (all are logged).
"""

import argparse
import sys

import jaxgran

jaxgran.configure()  # float64, JAXGRAN_CPU_DEVICES or one CPU device per core: before JAX starts
from jaxgran.search.runs import experiment, options  # noqa: E402


def parser() -> argparse.ArgumentParser:
    """This command line: the options every search script shares (`options.parser`) and the experiment's."""
    defaults = experiment.default_config()
    plain = ("population", "generations", "runs", "crossover", "bit_flip", "lcb_level")
    parser = options.parser(__doc__, defaults, plain, confirms="the final fronts")
    parser.add_argument("--distinct", action="store_true",
                        help="eliminate duplicate offspring, as pymoo does (off: the paper's loop)")
    parser.add_argument("--functions", nargs="+", default=defaults["functions"], metavar="GATE",
                        help="one gate per drive frequency (default: AND XOR, the paper's)")
    parser.add_argument("--measure", default=defaults["measure"], choices=["gain", "contrast"])
    parser.add_argument("--replicas", type=int, default=1, help="replicas of a new material (default 1)")
    parser.add_argument("--max-replicas", type=int, default=None,
                        help="replicas a guarded entrant may accumulate (default: --replicas, no guard)")
    parser.add_argument("--objective", default=defaults["objective"], choices=["mean", "lcb"])
    parser.add_argument("--budget", type=int, default=None, help="stop after this many replica-runs")
    parser.add_argument("--wall-budget", type=float, default=None,
                        help="stop before a generation that would end past this many seconds")
    return parser


def main() -> int:
    return options.main(parser(), experiment.default_config, experiment.run, "nsga2-{preset}")


if __name__ == "__main__":
    sys.exit(main())
