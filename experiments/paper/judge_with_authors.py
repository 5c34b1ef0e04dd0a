"""The authors' own simulator as the judge of our gecco2022 front (docs/paper.md).

    python experiments/paper/judge_with_authors.py --authors PATH [--out runs/paper] [--draws 4] [--replicas 16]
                                             [--workers 2]

PATH is a checkout of github AtoosaParsa/gecco-2022 (its `AND-XOR` folder is imported, unchanged; it
is never part of jaxgran). Four materials of the reproduction's gecco2022 NSGA-II front (run 0, the
run of Figs. 3b and 4) are measured by both codes: the two extremes (largest AND-ness, largest
XOR-ness, search values), the chosen material of Figs. 5 and 6, and front members from the middle of
the others by AND-ness until four are distinct. Theirs: their FIRE, then `--draws` trajectories per frequency and case: the
unperturbed relaxed state, and that state with every disk but the inputs displaced by normal noise of
std 1e-10 D (the same nudge for the six runs of a draw; docs/chaos.md). Their gain is computed as their
`evaluate` computes it. Ours: `--replicas` replicas of `jaxgran.evaluate` in gecco2022 (replica 0
unperturbed, the others nudged the same way). A case regular in ours (not flagged chaotic) must agree to
1e-6 in every draw; in a chaotic one, their draws should fall inside our distribution (|z| <= 3 against
our replica mean and std). Writes `<out>/gecco2022/authors/authors.json`; `reproduce_paper.py` copies it
into docs/paper/ and the page reports it.
"""

import argparse
import multiprocessing
import pathlib
import sys
import time

import numpy as np
from tqdm import tqdm

import authors_code as their
from authors_code import CASES, NUDGE, STEPS

FREQUENCIES = (7.0, 10.0)


def _their_setup(genome: str) -> dict:
    """Their `evaluate`'s constants (AND-XOR/MOO.py) for a genome: unit masses, stiffnesses 1 and 10."""
    return dict(their.sheet(), mass=np.zeros(30) + 1, k_list=np.array([1.0, 10.0, 10.0 / 11.0]),
                k_type=np.array([int(b) for b in genome]))


def _their_fire(genome: str):
    import MD_functions as md

    s = _their_setup(genome)
    x, y, _ = md.FIRE_YFixed_ConstV_DiffK(1e6, s["N"], s["x0"], s["y0"], s["D"], s["mass"], s["Lx"], s["Ly"],
                                          s["k_list"], s["k_type"])
    return np.asarray(x), np.asarray(y)


def _their_gain(task):
    """One of their driven runs from a (nudged) relaxed state; their gain out / (in1 + in2)."""
    import MD_functions as md

    genome, x, y, w, case = task
    s = _their_setup(genome)
    a1, a2 = CASES[case]
    freq, in1, in2, out, *_ = md.MD_VibrSP_ConstV_Yfixed_DiffK(
        s["k_list"], s["k_type"], 1, STEPS, s["N"], x, y, s["D"], s["mass"], [s["Lx"], s["Ly"]], w, a1, s["ind_in1"],
        a2, s["ind_in2"], s["ind_out"])
    return their.gain(freq, in1, in2, out, w)


def pick(front: list, chosen: str) -> list:
    """`(genome, role)` of the four materials judged (module docstring); after `jaxgran.configure`."""
    from jaxgran.search.runs import paper

    roles = {"andness": "largest AND-ness", "xorness": "largest XOR-ness"}
    picked = {genome: roles[n] for n, genome in paper.run0_extremes(front).items()}
    run0 = sorted((p for p in front if p["run"] == 0 and p["andness"] is not None), key=lambda p: p["andness"])
    picked.setdefault(chosen, "chosen (Figs. 5, 6)")
    rest = [p for p in run0 if p["genome"] not in picked]
    while rest and len(picked) < 4:  # four distinct materials where the front has them
        picked[rest.pop(len(rest) // 2)["genome"]] = "middle of the rest"
    return list(picked.items())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--authors", type=pathlib.Path, required=True, help="a checkout of AtoosaParsa/gecco-2022")
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/paper"))
    parser.add_argument("--draws", type=int, default=4)
    parser.add_argument("--replicas", type=int, default=16)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    code = args.authors / "AND-XOR"
    front_path, design_path = (args.out / "gecco2022" / p / f for p, f in (("nsga2", "front.json"),
                                                                           ("design", "summary.json")))
    for path, what in ((code / "MD_functions.py", "--authors"), (front_path, "--out"), (design_path, "--out")):
        if not path.exists():
            print(f"error: {what}: {path} does not exist", file=sys.stderr)
            return 2
    if args.draws < 2 or args.replicas < 2 or args.workers < 1:
        print("error: --draws and --replicas must be >= 2, --workers >= 1", file=sys.stderr)
        return 2
    sys.path.insert(0, str(code))

    import jaxgran

    jaxgran.configure(cpu_devices=1)
    from jaxgran import measurement
    from jaxgran.search import confirm
    from jaxgran.search.runs import run_folder

    materials = pick(run_folder.read_json(front_path), run_folder.read_json(design_path)["genome"])
    genomes = [g for g, _ in materials]
    start = time.perf_counter()
    with multiprocessing.get_context("spawn").Pool(args.workers, initializer=sys.path.insert, initargs=(0, str(code))) as pool:
        relaxed = list(tqdm(pool.imap(_their_fire, genomes), total=len(genomes), desc="their FIRE"))
        tasks = [(g, *their.nudged(x, y, int(g, 2), d), w, c) for g, (x, y) in zip(genomes, relaxed)
                 for d in range(args.draws)
                 for w in FREQUENCIES for c in CASES]
        gains = list(tqdm(pool.imap(_their_gain, tasks), total=len(tasks), desc="their driven runs"))
        theirs = np.array(gains).reshape(len(genomes), args.draws, len(FREQUENCIES), len(CASES))
    their_seconds = time.perf_counter() - start
    ours = jaxgran.evaluate(genomes, jaxgran.gecco2022(), replicas=args.replicas, jitter=NUDGE,
                            seed=confirm.SEED_OFFSET)
    order = [measurement.DRIVEN.index(c) for c in CASES]
    records, cases = [], []
    for i, (genome, role) in enumerate(materials):
        mine = []
        for f, w in enumerate(FREQUENCIES):
            for j, case in enumerate(CASES):
                mine.append({"case": f"{case}@{w:g}", **their.judge_case(
                    theirs[i, :, f, j], ours.replica_gains[i, :, f, order[j]], not bool(ours.chaotic[i, f, order[j]]))})
        records.append({"genome": genome, "role": role, "cases": mine})
        cases += mine
    their.report(args.out / "gecco2022" / "authors", args.authors,
                 f"AtoosaParsa/gecco-2022, AND-XOR, commit {{commit}}; run unchanged beside ours, not part of jaxgran): "
                 f"their FIRE, then {args.draws} draws per case: unperturbed, and nudged by {NUDGE:g} D. Ours: "
                 f"{args.replicas} replicas of gecco2022, replica 0 unperturbed",
                 f"{their_seconds / len(genomes) / args.draws:.0f} s per evaluation (FIRE + 6 runs) on {args.workers} "
                 f"worker(s)", records, cases, args.draws, args.replicas, their_seconds)
    return 0


if __name__ == "__main__":
    sys.exit(main())
