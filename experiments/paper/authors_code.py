"""The authors' own simulators as judges of ours: the gecco2022 front (`reproduce_paper.py --authors PATH`,
`judge_front`) and the EvoApplications 2022 mass model (`run_evoapps2022.py --authors PATH`, `judge_mass_model`).

Their sheet as their `evaluate`s set it up, their interpolated DFT, the nudge of a draw, and the verdict
of one case: a case regular in ours (not flagged chaotic) must agree to `TOLERANCE` in every draw; in a
chaotic one, their draws should fall inside our replica distribution (|z| <= 3 against our replica
mean and std). Their code is run beside ours, unchanged; it is never part of jaxgran. A judgement is
written once: where `authors.json` holds one with the same settings (their commit, draws, replicas,
nudge, the genomes judged) it is read back (`held`), with other settings it is refused. Until
2026-12-24 the two judges were the scripts `judge_with_authors.py` and `judge_mass_model.py`.
"""

import multiprocessing
import pathlib
import subprocess
import sys
import time

import numpy as np

AMPLITUDE, STEPS = 1e-2, 1e4
CASES = {"01": (0.0, AMPLITUDE), "10": (AMPLITUDE, 0.0), "11": (AMPLITUDE, AMPLITUDE)}  # (input 1, input 2)
NUDGE = 1e-10
TOLERANCE = 1e-6
FRONT_CODE, MASS_CODE = "AND-XOR", "AND-ness"  # the folders of gecco-2022 and AcousticLogicGates run
FREQUENCIES = (7.0, 10.0)  # the front's
W, HEAVY, LIGHT = 7.0, 10.0, 1.0  # the mass model's frequency and masses (1 = heavy)


def sheet() -> dict:
    """Their 6 x 5 sheet, as their `evaluate`s build it: constants, lattice `x0, y0`, diameters `D` and ports."""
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
    return dict(N=n, Lx=lx, Ly=ly, D=diameter, x0=x0, y0=y0, ind_in1=ind_in1, ind_in2=ind_in1 + 2,
                ind_out=int(n - int((n_col + 1) / 2)))


def interpolated(freq, spectrum, w: float) -> float:
    """Their read of a spectrum at `w`: linear between the two bins around it."""
    i = np.where(freq > w)[0][0]
    return spectrum[i - 1] + (spectrum[i] - spectrum[i - 1]) * ((w - freq[i - 1]) / (freq[i] - freq[i - 1]))


def gain(freq, in1, in2, out, w: float) -> float:
    """Their gain at `w`: out / (in1 + in2)."""
    return float(interpolated(freq, out, w) / (interpolated(freq, in1, w) + interpolated(freq, in2, w)))


def nudged(x, y, key: int, draw: int):
    """Draw `draw` of a relaxed state `x, y`: itself for draw 0, else every disk but the inputs displaced
    by normal noise of std `NUDGE * D` (seeded by `key` and the draw)."""
    if draw == 0:
        return x, y
    s = sheet()
    free = np.ones(s["N"], bool)
    free[[s["ind_in1"], s["ind_in2"]]] = False
    noise = np.random.default_rng([20221, draw, key]).normal(0.0, NUDGE * s["D"][0], (int(free.sum()), 2))
    x, y = x.copy(), y.copy()
    x[free] += noise[:, 0]
    y[free] += noise[:, 1]
    return x, y


def judge_case(theirs: np.ndarray, replicas: np.ndarray, regular: bool) -> dict:
    """One case: their draws `[D]` against our replica gains `[R]` (replica 0 unperturbed)."""
    mean, std = float(replicas.mean()), float(replicas.std(ddof=1))
    record = {"theirs": theirs.tolist(), "ours_mean": mean, "ours_std": std, "ours_replica0": float(replicas[0]),
              "regular": regular}
    if regular:
        worst = float(np.abs(theirs - replicas[0]).max())
        record.update(agrees=worst <= TOLERANCE, largest_difference=worst,
                      verdict=f"{'agrees' if worst <= TOLERANCE else 'DIFFERS'}: largest difference {worst:.1e}")
    else:
        z = np.abs(theirs - mean) / std
        record.update(inside=int((z <= 3).sum()),
                      verdict=f"{int((z <= 3).sum())} of {len(theirs)} draws inside (largest |z| {z.max():.1f})")
    return record


def verdict(cases: list, replicas: int) -> str:
    """The verdict over every judged case (`judge_case` records)."""
    regular = [c for c in cases if c["regular"]]
    chaotic = [c for c in cases if not c["regular"]]
    text = (f"every regular case ({len(regular)}) agrees to {TOLERANCE:g} in every draw"
            if all(c["agrees"] for c in regular) else
            f"{sum(not c['agrees'] for c in regular)} of {len(regular)} regular cases differ by more than {TOLERANCE:g}")
    if chaotic:
        draws = sum(len(c["theirs"]) for c in chaotic)
        text += (f"; of their {draws} draws of chaotic cases, {sum(c['inside'] for c in chaotic)} fall inside our "
                 f"{replicas}-replica distributions (|z| <= 3)")
    return text


def report(out, checkout, setup: str, timing: str, materials: list, cases: list, draws: int, replicas: int,
           seconds: float) -> str:
    """Write `out/authors.json` (the protocol: their code at its commit, `setup` of both sides, the judging
    rule and `timing`; the `materials` records; the `verdict` over their `cases`), print the verdict and
    the file, and return the verdict. Call after `jaxgran.configure()`."""
    from jaxgran.search.runs import run_folder

    name = commit(checkout)
    text = verdict(cases, replicas)
    result = {"protocol": (f"Their code (github {setup.format(commit=name[:7])}. A regular case (ours not flagged "
                           f"chaotic) must agree with ours to {TOLERANCE:g} in every draw; a chaotic one is judged by "
                           f"|their draw - our mean| / our std. Their code took {timing}."),
              "materials": materials, "verdict": text, "authors_commit": name, "draws": draws, "replicas": replicas,
              "nudge": NUDGE, "their_wall_seconds": seconds, "provenance": run_folder.provenance()}
    out.mkdir(parents=True, exist_ok=True)
    run_folder.write_json(out / "authors.json", result)
    print(text)
    print(f"written {out / 'authors.json'}")
    return text


def commit(checkout) -> str:
    """The git commit of a checkout of their code ("unknown" where it is not one)."""
    out = subprocess.run(["git", "-C", str(checkout), "rev-parse", "HEAD"], capture_output=True, text=True)
    return out.stdout.strip() or "unknown"


def check(authors: pathlib.Path, folder: str, draws: int, replicas: int, workers: int, materials: int = 1) -> pathlib.Path:
    """Their code's folder `authors/folder`, after the settings are checked (ValueError, one line, before
    any work): `authors` must hold their `MD_functions.py`, `draws` and `replicas` >= 2, `workers` and
    `materials` >= 1."""
    code = pathlib.Path(authors) / folder
    if not (code / "MD_functions.py").exists():
        raise ValueError(f"--authors: {code / 'MD_functions.py'} does not exist (not a checkout of their code)")
    if draws < 2 or replicas < 2 or workers < 1 or materials < 1:
        raise ValueError(f"--judge-draws and --judge-replicas must be >= 2, --judge-workers and --judge-materials "
                         f">= 1, got {draws}, {replicas}, {workers}, {materials}")
    return code


def held(path: pathlib.Path, authors: pathlib.Path, draws: int, replicas: int, genomes: list | None = None):
    """The judgement at `path` (an `authors.json`) where it was made with these settings (their commit,
    `draws`, `replicas`, `NUDGE`, and `genomes` unless None); None where there is none. ValueError where
    it holds other settings. Call after `jaxgran.configure()`."""
    from jaxgran.search.runs import run_folder

    if not path.exists():
        return None
    record = run_folder.read_json(path)
    mine = {"authors_commit": commit(authors), "draws": draws, "replicas": replicas, "nudge": NUDGE}
    theirs = {k: record[k] for k in mine}
    if genomes is not None:
        mine["genomes"], theirs["genomes"] = list(genomes), [m["genome"] for m in record["materials"]]
    if mine != theirs:
        other = ", ".join(f"{k} {theirs[k]} (not {mine[k]})" for k in mine if mine[k] != theirs[k])
        raise ValueError(f"{path} holds a judgement with other settings: {other}; use another --out")
    return record


def _pool(code: pathlib.Path, workers: int):
    return multiprocessing.get_context("spawn").Pool(workers, initializer=sys.path.insert, initargs=(0, str(code)))


# ---- the gecco2022 front, judged by AtoosaParsa/gecco-2022 ----------------------------------------
def _front_setup(genome: str) -> dict:
    """Their `evaluate`'s constants (AND-XOR/MOO.py) for a genome: unit masses, stiffnesses 1 and 10."""
    return dict(sheet(), mass=np.zeros(30) + 1, k_list=np.array([1.0, 10.0, 10.0 / 11.0]),
                k_type=np.array([int(b) for b in genome]))


def _front_fire(genome: str):
    import MD_functions as md

    s = _front_setup(genome)
    x, y, _ = md.FIRE_YFixed_ConstV_DiffK(1e6, s["N"], s["x0"], s["y0"], s["D"], s["mass"], s["Lx"], s["Ly"],
                                          s["k_list"], s["k_type"])
    return np.asarray(x), np.asarray(y)


def _front_gain(task):
    """One of their driven runs from a (nudged) relaxed state; their gain out / (in1 + in2)."""
    import MD_functions as md

    genome, x, y, w, case = task
    s = _front_setup(genome)
    a1, a2 = CASES[case]
    freq, in1, in2, out, *_ = md.MD_VibrSP_ConstV_Yfixed_DiffK(
        s["k_list"], s["k_type"], 1, STEPS, s["N"], x, y, s["D"], s["mass"], [s["Lx"], s["Ly"]], w, a1, s["ind_in1"],
        a2, s["ind_in2"], s["ind_out"])
    return gain(freq, in1, in2, out, w)


def pick(front: list, chosen: str) -> list:
    """`(genome, role)` of the four materials of the front judged (`judge_front`); after `jaxgran.configure`."""
    from jaxgran.search.runs import paper

    roles = {"andness": "largest AND-ness", "xorness": "largest XOR-ness"}
    picked = {genome: roles[n] for n, genome in paper.run0_extremes(front).items()}
    run0 = sorted((p for p in front if p["run"] == 0 and p["andness"] is not None), key=lambda p: p["andness"])
    picked.setdefault(chosen, "chosen (Figs. 5, 6)")
    rest = [p for p in run0 if p["genome"] not in picked]
    while rest and len(picked) < 4:  # four distinct materials where the front has them
        picked[rest.pop(len(rest) // 2)["genome"]] = "middle of the rest"
    return list(picked.items())


def judge_front(authors: pathlib.Path, out: pathlib.Path, draws: int = 4, replicas: int = 16, workers: int = 2) -> str:
    """The authors' simulator (a checkout `authors` of AtoosaParsa/gecco-2022, its `AND-XOR` folder imported
    unchanged) judges the reproduction's gecco2022 NSGA-II front in the run folder `out` (`reproduce_paper.py`'s
    `--out`; its nsga2 and design parts finished). Four materials of run 0 (the run of Figs. 3b and 4; `pick`):
    the two extremes (largest AND-ness, largest XOR-ness, search values), the chosen material of Figs. 5 and 6,
    and front members from the middle of the others by AND-ness until four are distinct. Theirs: their FIRE,
    then `draws` trajectories per frequency and case: the unperturbed relaxed state, and that state with every
    disk but the inputs displaced by normal noise of std `NUDGE` D (the same nudge for the six runs of a draw;
    docs/chaos.md); their gain as their `evaluate` computes it. Ours: `replicas` replicas of `jaxgran.evaluate`
    in gecco2022 (replica 0 unperturbed, the others nudged the same way). Writes
    `out/gecco2022/authors/authors.json` (read back where it holds these settings, `held`), which `paper.export`
    copies into docs/paper/ for the page; returns the verdict. Call after `jaxgran.configure()`."""
    import jaxgran
    from tqdm import tqdm

    from jaxgran import measurement
    from jaxgran.search import confirm
    from jaxgran.search.runs import run_folder

    code = check(authors, FRONT_CODE, draws, replicas, workers)
    target = out / "gecco2022" / "authors"
    front = run_folder.read_json(out / "gecco2022" / "nsga2" / "front.json")
    materials = pick(front, run_folder.read_json(out / "gecco2022" / "design" / "summary.json")["genome"])
    genomes = [g for g, _ in materials]
    record = held(target / "authors.json", authors, draws, replicas, genomes)
    if record is not None:
        print(f"the authors' judgement: finished, read back from {target / 'authors.json'}\n{record['verdict']}")
        return record["verdict"]
    sys.path.insert(0, str(code))
    start = time.perf_counter()
    with _pool(code, workers) as pool:
        relaxed = list(tqdm(pool.imap(_front_fire, genomes), total=len(genomes), desc="their FIRE"))
        tasks = [(g, *nudged(x, y, int(g, 2), d), w, c) for g, (x, y) in zip(genomes, relaxed)
                 for d in range(draws) for w in FREQUENCIES for c in CASES]
        gains = list(tqdm(pool.imap(_front_gain, tasks), total=len(tasks), desc="their driven runs"))
        theirs = np.array(gains).reshape(len(genomes), draws, len(FREQUENCIES), len(CASES))
    their_seconds = time.perf_counter() - start
    ours = jaxgran.evaluate(genomes, jaxgran.gecco2022(), replicas=replicas, jitter=NUDGE, seed=confirm.SEED_OFFSET)
    order = [measurement.DRIVEN.index(c) for c in CASES]
    records, cases = [], []
    for i, (genome, role) in enumerate(materials):
        mine = []
        for f, w in enumerate(FREQUENCIES):
            for j, case in enumerate(CASES):
                mine.append({"case": f"{case}@{w:g}", **judge_case(
                    theirs[i, :, f, j], ours.replica_gains[i, :, f, order[j]], not bool(ours.chaotic[i, f, order[j]]))})
        records.append({"genome": genome, "role": role, "cases": mine})
        cases += mine
    return report(target, authors,
                  f"AtoosaParsa/gecco-2022, AND-XOR, commit {{commit}}; run unchanged beside ours, not part of jaxgran): "
                  f"their FIRE, then {draws} draws per case: unperturbed, and nudged by {NUDGE:g} D. Ours: "
                  f"{replicas} replicas of gecco2022, replica 0 unperturbed",
                  f"{their_seconds / len(genomes) / draws:.0f} s per evaluation (FIRE + 6 runs) on {workers} "
                  f"worker(s)", records, cases, draws, replicas, their_seconds)


# ---- the EvoApplications 2022 mass model, judged by AtoosaParsa/AcousticLogicGates ----------------
def _masses(genome: str) -> np.ndarray:
    return np.where(np.array([int(b) for b in genome]) == 1, HEAVY, LIGHT)


def _mass_descent(genome: str):
    import MD_functions as md

    s = sheet()
    x, y, _ = md.MD_YFixed_ConstV_SP_SD_2(1e5, s["N"], s["x0"], s["y0"], s["D"], _masses(genome), s["Lx"], s["Ly"])
    return np.asarray(x), np.asarray(y)


def _mass_gain(task):
    """One of their driven runs (`switch.evaluate`'s call) from a (nudged) relaxed state; their gain."""
    import MD_functions as md

    genome, x, y, case = task
    s = sheet()
    a1, a2 = CASES[case]
    freq, in1, in2, out, *_ = md.MD_VibrSP_ConstV_Yfixed_FixSpr2(
        1, 1, STEPS, s["N"], x, y, s["D"], _masses(genome), [s["Lx"], s["Ly"]], W, a1, s["ind_in1"], a2,
        s["ind_in2"], s["ind_out"])
    return gain(freq, in1, in2, out, W)


def mass_genomes(count: int, seed: int) -> list[str]:
    """All light, all heavy, then random genomes (`default_rng(seed)`), `count` in all."""
    rng = np.random.default_rng(seed)
    random = ["".join(map(str, rng.integers(0, 2, 30))) for _ in range(max(0, count - 2))]
    return (["0" * 30, "1" * 30] + random)[:count]


def judge_mass_model(authors: pathlib.Path, out: pathlib.Path, materials: int = 10, draws: int = 2,
                     replicas: int = 16, workers: int = 2, seed: int = 0) -> str:
    """The authors' simulator (a checkout `authors` of AtoosaParsa/AcousticLogicGates, its `AND-ness` folder
    imported unchanged) judges jaxgran's EvoApplications 2022 mass model. `materials` binary mass genomes
    (1 = heavy, mass 10; 0 = light, 1; `mass_genomes`). Theirs, as their `evaluate` runs them: their steepest
    descent once, with the first genome's masses (their code relaxes once and caches the state in
    `initialPos.dat` for every later genome), then `draws` trajectories of the cases 01, 10 and 11 at w = 7
    per genome, their `MD_VibrSP_ConstV_Yfixed_FixSpr2` (on-site springs, drag 1, a = F/m): the unperturbed
    relaxed state, and that state nudged by `NUDGE` D. Their gain out / (in1 + in2), their AND-ness
    `2 g11 / (g10 + g01)` and XOR-ness (its inverse). Ours: `replicas` replicas of `jaxgran.evaluate` in
    `evoapps2022_mass` (replica 0 unperturbed, the others nudged the same way). Writes
    `out/authors/authors.json` (read back where it holds these settings, `held`); returns the verdict.
    Call after `jaxgran.configure()`."""
    import jaxgran
    from tqdm import tqdm

    from jaxgran import measurement
    from jaxgran.search import confirm

    code = check(authors, MASS_CODE, draws, replicas, workers, materials)
    chosen = mass_genomes(materials, seed)
    record = held(out / "authors" / "authors.json", authors, draws, replicas, chosen)
    if record is not None:
        print(f"the authors' judgement: finished, read back from {out / 'authors' / 'authors.json'}\n"
              f"{record['verdict']}")
        return record["verdict"]
    sys.path.insert(0, str(code))
    start = time.perf_counter()
    x, y = _mass_descent(chosen[0])  # once, their cache: every genome starts from it
    with _pool(code, workers) as pool:
        tasks = [(g, *nudged(x, y, int(g, 2), d), c) for g in chosen for d in range(draws) for c in CASES]
        gains = list(tqdm(pool.imap(_mass_gain, tasks), total=len(tasks), desc="their driven runs"))
    theirs = np.array(gains).reshape(len(chosen), draws, len(CASES))
    their_seconds = time.perf_counter() - start
    ours = jaxgran.evaluate(chosen, jaxgran.evoapps2022_mass(), replicas=replicas, jitter=NUDGE,
                            seed=confirm.SEED_OFFSET)
    order = [measurement.DRIVEN.index(c) for c in CASES]  # their cases in our order
    records, cases = [], []
    for i, genome in enumerate(chosen):
        mine = [{"case": f"{case}@{W:g}", **judge_case(theirs[i, :, j], ours.replica_gains[i, :, 0, order[j]],
                                                         not bool(ours.chaotic[i, 0, order[j]]))}
                for j, case in enumerate(CASES)]
        g01, g10, g11 = theirs[i, 0]
        records.append({"genome": genome, "cases": mine, "their_andness": float(2 * g11 / (g10 + g01)),
                        "their_xorness": float((g10 + g01) / (2 * g11)), "ours_andness": float(ours.andness[i]),
                        "ours_andness_sem": float(ours.andness_sem[i]), "ours_xorness": float(ours.xorness[i]),
                        "ours_xorness_sem": float(ours.xorness_sem[i]), "ours_valid": bool(ours.valid[i])})
        cases += mine
    return report(out / "authors", authors,
                  f"AtoosaParsa/AcousticLogicGates, AND-ness, commit {{commit}}; run unchanged beside ours, not part of "
                  f"jaxgran): their steepest descent once (their cache), then {draws} draws per case at w = {W:g}: "
                  f"unperturbed, and nudged by {NUDGE:g} D. Ours: {replicas} replicas of evoapps2022_mass, replica "
                  f"0 unperturbed", f"{their_seconds:.0f} s in all on {workers} worker(s)", records, cases,
                  draws, replicas, their_seconds)
