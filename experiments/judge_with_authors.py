"""The authors' own simulator as the judge of our gecco2022 front (docs/paper.md).

    python experiments/judge_with_authors.py --authors PATH [--out runs/paper] [--draws 4] [--replicas 16]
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

AMPLITUDE, STEPS, FREQUENCIES = 1e-2, 1e4, (7.0, 10.0)
CASES = {"01": (0.0, AMPLITUDE), "10": (AMPLITUDE, 0.0), "11": (AMPLITUDE, AMPLITUDE)}  # (input 1, input 2)
NUDGE = 1e-10
TOLERANCE = 1e-6


def _their_setup(genome: str) -> dict:
    """Their `evaluate`'s constants and lattice (AND-XOR/MOO.py), for a genome."""
    n_col, n_row, d0, dphi = 6, 5, 0.1, 0.1
    n = n_col * n_row
    lx, ly = d0 * n_col, (n_row - 1) * np.sqrt(3) / 2 * d0 + d0
    phi0 = n * np.pi * d0 ** 2 / 4 / (lx * ly)
    diameter = np.zeros(n) + d0 * np.sqrt(1 + dphi / phi0)
    x0, y0 = np.zeros(n), np.zeros(n)
    for i_row in range(1, n_row + 1):
        for i_col in range(1, n_col + 1):
            ind = (i_row - 1) * n_col + i_col - 1
            x0[ind] = (i_col - 1) * d0 + (0.5 * d0 if i_row % 2 == 0 else 0)
            y0[ind] = (i_row - 1) * np.sqrt(3) / 2 * d0
    y0 = y0 + 0.5 * d0
    ind_in1 = int((n_col + 1) / 2) - 1
    return dict(N=n, Lx=lx, Ly=ly, D=diameter, x0=x0, y0=y0, mass=np.zeros(n) + 1,
                k_list=np.array([1.0, 10.0, 10.0 / 11.0]), k_type=np.array([int(b) for b in genome]),
                ind_in1=ind_in1, ind_in2=ind_in1 + 2, ind_out=int(n - int((n_col + 1) / 2)))


def _their_fire(genome: str):
    import MD_functions as md

    s = _their_setup(genome)
    x, y, _ = md.FIRE_YFixed_ConstV_DiffK(1e6, s["N"], s["x0"], s["y0"], s["D"], s["mass"], s["Lx"], s["Ly"],
                                          s["k_list"], s["k_type"])
    return np.asarray(x), np.asarray(y)


def _interpolated(freq, spectrum, w):
    i = np.where(freq > w)[0][0]
    return spectrum[i - 1] + (spectrum[i] - spectrum[i - 1]) * ((w - freq[i - 1]) / (freq[i] - freq[i - 1]))


def _their_gain(task):
    """One of their driven runs from a (nudged) relaxed state; their gain out / (in1 + in2)."""
    import MD_functions as md

    genome, x, y, w, case = task
    s = _their_setup(genome)
    a1, a2 = CASES[case]
    freq, in1, in2, out, *_ = md.MD_VibrSP_ConstV_Yfixed_DiffK(
        s["k_list"], s["k_type"], 1, STEPS, s["N"], x, y, s["D"], s["mass"], [s["Lx"], s["Ly"]], w, a1, s["ind_in1"],
        a2, s["ind_in2"], s["ind_out"])
    return float(_interpolated(freq, out, w) / (_interpolated(freq, in1, w) + _interpolated(freq, in2, w)))


def _nudged(genome: str, x, y, draw: int):
    if draw == 0:
        return x, y
    s = _their_setup(genome)
    free = np.ones(s["N"], bool)
    free[[s["ind_in1"], s["ind_in2"]]] = False
    rng = np.random.default_rng([20221, draw, int(genome, 2)])
    noise = rng.normal(0.0, NUDGE * s["D"][0], (int(free.sum()), 2))
    x, y = x.copy(), y.copy()
    x[free] += noise[:, 0]
    y[free] += noise[:, 1]
    return x, y


def pick(front: list, chosen: str) -> list:
    """`(genome, role)` of the four materials judged (module docstring)."""
    run0 = sorted((p for p in front if p["run"] == 0), key=lambda p: p["andness"])
    picked = {max(run0, key=lambda p: p["andness"])["genome"]: "largest AND-ness",
              max(run0, key=lambda p: p["xorness"])["genome"]: "largest XOR-ness"}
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
        tasks = [(g, *_nudged(g, x, y, d), w, c) for g, (x, y) in zip(genomes, relaxed) for d in range(args.draws)
                 for w in FREQUENCIES for c in CASES]
        gains = list(tqdm(pool.imap(_their_gain, tasks), total=len(tasks), desc="their driven runs"))
        theirs = np.array(gains).reshape(len(genomes), args.draws, len(FREQUENCIES), len(CASES))
    their_seconds = time.perf_counter() - start
    ours = jaxgran.evaluate(genomes, jaxgran.gecco2022(), replicas=args.replicas, jitter=NUDGE,
                            seed=confirm.SEED_OFFSET)
    order = [measurement.DRIVEN.index(c) for c in CASES]
    records, regular_ok, inside, chaotic_draws = [], True, 0, 0
    for i, (genome, role) in enumerate(materials):
        cases = []
        for f, w in enumerate(FREQUENCIES):
            for j, case in enumerate(CASES):
                reps = ours.replica_gains[i, :, f, order[j]]
                mean, std = float(reps.mean()), float(reps.std(ddof=1))
                regular = not bool(ours.chaotic[i, f, order[j]])
                t = theirs[i, :, f, j]
                if regular:
                    worst = float(np.abs(t - reps[0]).max())
                    ok = worst <= TOLERANCE
                    regular_ok &= ok
                    verdict = f"{'agrees' if ok else 'DIFFERS'}: largest difference {worst:.1e}"
                else:
                    z = np.abs(t - mean) / std
                    inside += int((z <= 3).sum())
                    chaotic_draws += len(t)
                    verdict = f"{int((z <= 3).sum())} of {len(t)} draws inside (largest |z| {z.max():.1f})"
                cases.append({"case": f"{case}@{w:g}", "theirs": t.tolist(), "ours_mean": mean, "ours_std": std,
                              "ours_replica0": float(reps[0]), "regular": regular, "verdict": verdict})
        records.append({"genome": genome, "role": role, "cases": cases})
    verdict = (f"every regular case agrees to {TOLERANCE:g} in every draw" if regular_ok else
               f"some regular case differs by more than {TOLERANCE:g}")
    if chaotic_draws:
        verdict += (f"; of their {chaotic_draws} draws of chaotic cases, {inside} fall inside our {args.replicas}-replica "
                    f"distributions (|z| <= 3)")
    commit = "unknown"
    head = args.authors / ".git"
    if head.exists():
        import subprocess
        commit = subprocess.run(["git", "-C", str(args.authors), "rev-parse", "HEAD"], capture_output=True,
                                text=True).stdout.strip()
    result = {"protocol": (f"Their code (github AtoosaParsa/gecco-2022, AND-XOR, commit {commit[:7] or 'unknown'}; "
                           f"run unchanged beside ours, not part of jaxgran): their FIRE, then {args.draws} draws per "
                           f"case: unperturbed, and nudged by {NUDGE:g} D. Ours: {args.replicas} replicas of gecco2022, "
                           f"replica 0 unperturbed. A regular case (ours not flagged chaotic) must agree with ours to "
                           f"{TOLERANCE:g} in every draw; a chaotic one is judged by |their draw - our mean| / our std. "
                           f"Their code took {their_seconds / len(genomes) / args.draws:.0f} s per evaluation "
                           f"(FIRE + 6 runs) on {args.workers} worker(s)."),
              "materials": records, "verdict": verdict, "authors_commit": commit, "draws": args.draws,
              "replicas": args.replicas, "nudge": NUDGE, "their_wall_seconds": their_seconds,
              "provenance": run_folder.provenance()}
    out = args.out / "gecco2022" / "authors"
    out.mkdir(parents=True, exist_ok=True)
    run_folder.write_json(out / "authors.json", result)
    print(verdict)
    print(f"written {out / 'authors.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
