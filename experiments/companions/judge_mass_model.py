"""The authors' own simulator as the judge of jaxgran's EvoApplications 2022 mass model (docs/search.md,
"Beyond the paper").

    python experiments/companions/judge_mass_model.py --authors PATH [--out runs/evoapps2022] [--materials 10]
                                           [--draws 2] [--replicas 16] [--workers 2] [--seed 0]

PATH is a checkout of github AtoosaParsa/AcousticLogicGates (its `AND-ness` folder is imported,
unchanged; it is never part of jaxgran). `--materials` binary mass genomes (1 = heavy, mass 10; 0 =
light, 1): all light, all heavy, then random ones (`default_rng(seed)`). Theirs, as their `evaluate`
runs them: their steepest descent once, with the first genome's masses (their code relaxes once and
caches the state in `initialPos.dat` for every later genome), then `--draws` trajectories of the cases
01, 10 and 11 at w = 7 per genome, their `MD_VibrSP_ConstV_Yfixed_FixSpr2` (on-site springs, drag 1,
a = F/m): the unperturbed relaxed state, and that state nudged by 1e-10 D. Their gain out / (in1 + in2),
their AND-ness `2 g11 / (g10 + g01)` and XOR-ness (its inverse). Ours: `--replicas` replicas of
`jaxgran.evaluate` in `evoapps2022_mass` (replica 0 unperturbed, the others nudged the same way).
Judged case by case as `authors_code` says. Writes `<out>/authors/authors.json`.
"""

import argparse
import multiprocessing
import pathlib
import sys
import time

import numpy as np
from tqdm import tqdm

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "paper"))  # authors_code.py
import authors_code as their  # noqa: E402
from authors_code import CASES, NUDGE, STEPS  # noqa: E402

W = 7.0
HEAVY, LIGHT = 10.0, 1.0


def _masses(genome: str) -> np.ndarray:
    return np.where(np.array([int(b) for b in genome]) == 1, HEAVY, LIGHT)


def _their_descent(genome: str):
    import MD_functions as md

    s = their.sheet()
    x, y, _ = md.MD_YFixed_ConstV_SP_SD_2(1e5, s["N"], s["x0"], s["y0"], s["D"], _masses(genome), s["Lx"], s["Ly"])
    return np.asarray(x), np.asarray(y)


def _their_gain(task):
    """One of their driven runs (`switch.evaluate`'s call) from a (nudged) relaxed state; their gain."""
    import MD_functions as md

    genome, x, y, case = task
    s = their.sheet()
    a1, a2 = CASES[case]
    freq, in1, in2, out, *_ = md.MD_VibrSP_ConstV_Yfixed_FixSpr2(
        1, 1, STEPS, s["N"], x, y, s["D"], _masses(genome), [s["Lx"], s["Ly"]], W, a1, s["ind_in1"], a2,
        s["ind_in2"], s["ind_out"])
    return their.gain(freq, in1, in2, out, W)


def genomes(count: int, seed: int) -> list[str]:
    """All light, all heavy, then random genomes (`default_rng(seed)`), `count` in all."""
    rng = np.random.default_rng(seed)
    random = ["".join(map(str, rng.integers(0, 2, 30))) for _ in range(max(0, count - 2))]
    return (["0" * 30, "1" * 30] + random)[:count]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--authors", type=pathlib.Path, required=True, help="a checkout of AtoosaParsa/AcousticLogicGates")
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/evoapps2022"))
    parser.add_argument("--materials", type=int, default=10)
    parser.add_argument("--draws", type=int, default=2)
    parser.add_argument("--replicas", type=int, default=16)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    code = args.authors / "AND-ness"
    if not (code / "MD_functions.py").exists():
        print(f"error: --authors: {code / 'MD_functions.py'} does not exist", file=sys.stderr)
        return 2
    if args.materials < 1 or args.draws < 2 or args.replicas < 2 or args.workers < 1:
        print("error: --materials must be >= 1, --draws and --replicas >= 2, --workers >= 1", file=sys.stderr)
        return 2
    sys.path.insert(0, str(code))

    import jaxgran

    jaxgran.configure(cpu_devices=1)
    from jaxgran import measurement
    from jaxgran.search import confirm

    chosen = genomes(args.materials, args.seed)
    start = time.perf_counter()
    x, y = _their_descent(chosen[0])  # once, their cache: every genome starts from it
    with multiprocessing.get_context("spawn").Pool(args.workers, initializer=sys.path.insert, initargs=(0, str(code))) as pool:
        tasks = [(g, *their.nudged(x, y, int(g, 2), d), c) for g in chosen for d in range(args.draws) for c in CASES]
        gains = list(tqdm(pool.imap(_their_gain, tasks), total=len(tasks), desc="their driven runs"))
    theirs = np.array(gains).reshape(len(chosen), args.draws, len(CASES))
    their_seconds = time.perf_counter() - start
    ours = jaxgran.evaluate(chosen, jaxgran.evoapps2022_mass(), replicas=args.replicas, jitter=NUDGE,
                            seed=confirm.SEED_OFFSET)
    order = [measurement.DRIVEN.index(c) for c in CASES]  # their cases in our order
    records, cases = [], []
    for i, genome in enumerate(chosen):
        mine = [{"case": f"{case}@{W:g}", **their.judge_case(theirs[i, :, j], ours.replica_gains[i, :, 0, order[j]],
                                                               not bool(ours.chaotic[i, 0, order[j]]))}
                for j, case in enumerate(CASES)]
        g01, g10, g11 = theirs[i, 0]
        records.append({"genome": genome, "cases": mine, "their_andness": float(2 * g11 / (g10 + g01)),
                        "their_xorness": float((g10 + g01) / (2 * g11)), "ours_andness": float(ours.andness[i]),
                        "ours_andness_sem": float(ours.andness_sem[i]), "ours_xorness": float(ours.xorness[i]),
                        "ours_xorness_sem": float(ours.xorness_sem[i]), "ours_valid": bool(ours.valid[i])})
        cases += mine
    their.report(args.out / "authors", args.authors,
                 f"AtoosaParsa/AcousticLogicGates, AND-ness, commit {{commit}}; run unchanged beside ours, not part of "
                 f"jaxgran): their steepest descent once (their cache), then {args.draws} draws per case at w = {W:g}: "
                 f"unperturbed, and nudged by {NUDGE:g} D. Ours: {args.replicas} replicas of evoapps2022_mass, replica "
                 f"0 unperturbed", f"{their_seconds:.0f} s in all on {args.workers} worker(s)", records, cases,
                 args.draws, args.replicas, their_seconds)
    return 0


if __name__ == "__main__":
    sys.exit(main())
