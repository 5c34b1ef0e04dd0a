"""What the two judges by the authors' own code share (`judge_with_authors.py`, `judge_mass_model.py`).

Their sheet as their `evaluate`s set it up, their interpolated DFT, the nudge of a draw, and the verdict
of one case: a case regular in ours (not flagged chaotic) must agree to `TOLERANCE` in every draw; in a
chaotic one, their draws should fall inside our replica distribution (|z| <= 3 against our replica
mean and std). Their code is run beside ours, unchanged; it is never part of jaxgran.
"""

import subprocess

import numpy as np

AMPLITUDE, STEPS = 1e-2, 1e4
CASES = {"01": (0.0, AMPLITUDE), "10": (AMPLITUDE, 0.0), "11": (AMPLITUDE, AMPLITUDE)}  # (input 1, input 2)
NUDGE = 1e-10
TOLERANCE = 1e-6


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
