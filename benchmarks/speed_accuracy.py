"""Speed against accuracy: what each knob costs and what it changes, against the exact path's own noise.

    python benchmarks/speed_accuracy.py [--samples 500] [--replicas 16] [--seed 0] [--out runs/speed-accuracy]
                                        [--cost-genomes 64] [--cost-rounds 4] [--retime]

The exact path is the physical preset in float64 (`dt = D/40`, 1e4 steps, FIRE's tolerance, every
contact: its lattice-bond shortcut is proven at every guard and falls back to all pairs). Every setting
evaluates the same `--samples` random materials with `--replicas` replicas each (its own replica seed),
and the exact path is measured twice with independent seeds, A and B. Per setting:
- cost: ms per evaluation (FIRE + 6 driven runs of one trajectory: the paper's protocol), measured apart
  from the accuracy, after it, side by side: every setting compiled on the first `--cost-genomes`
  materials, then timed in `--cost-rounds` rounds of 1-replica calls, all settings in each round (the
  order reversed every other round, so that a change in the machine's load hits all), the best round
  (median beside it); the speed-up is the exact path's best over the setting's. Kept in `costs.json`;
  `--retime` measures them again (say, on a quiet machine);
- the regular gains' error: `|g - g_A| / g_A` of the replica-mean gains of the cases regular in A (not
  flagged chaotic), median and worst over the valid materials;
- the rank agreement: Spearman's rho of AND-ness and of XOR-ness (replica means) with A, on materials
  valid in both.
The noise floor is rho(A, B): two measurements of the exact path agree no better than that, so a setting
whose rho is within 0.01 of it ranks materials as well as the exact path can. The cheapest setting within
0.01 of the floor on both objectives is printed (the rule for a `fast` preset). Each setting is written as it
ends (`results.json`); re-running the same command resumes. Writes `table.md` and `time_vs_rank.png`.
"""

import argparse
import pathlib
import time

import numpy as np
import tqdm

import jaxgran

jaxgran.configure()  # float64, JAXGRAN_CPU_DEVICES or one CPU device per core: before JAX starts
import jax  # noqa: E402
from jaxgran.search.runs import run_folder  # noqa: E402

EXACT = jaxgran.physical()
TOLERANCE = 0.01  # how far below the noise floor a chosen setting's rank agreement may be


def retimed(scene, factor: float, **changes):
    """`scene` with `dt` times `factor` over the same simulated time (steps and record scaled, so the
    frequency bins stay the same)."""
    return scene.replace(dt=scene.time_step * factor, steps=round(scene.steps / factor),
                         record_start=round(scene.record_start / factor), **changes)


SETTINGS = {
    "dt x2": retimed(EXACT, 2),
    "dt x4": retimed(EXACT, 4),
    "record 6000 steps, from 3000": EXACT.replace(steps=6000, record_start=3000),
    "record 4000 steps, from 2000": EXACT.replace(steps=4000, record_start=2000),
    "FIRE tolerance x1e3": EXACT.replace(fire_tolerance=EXACT.fire_tol * 1e3),
    "float32": EXACT.replace(dtype="float32"),
    "contacts: the authors' list (gecco2022)": jaxgran.gecco2022(),
    "float32, dt x2": retimed(EXACT, 2, dtype="float32"),
    "float32, dt x4": retimed(EXACT, 4, dtype="float32"),
    "dt x2, record 6000 from 3000": retimed(EXACT.replace(steps=6000, record_start=3000), 2),
    "float32, dt x2, record 6000 from 3000": retimed(EXACT.replace(steps=6000, record_start=3000), 2,
                                                     dtype="float32"),
    "fast preset (2026-12-14)": jaxgran.fast(),
}


def spearman(a: np.ndarray, b: np.ndarray) -> float:
    rank = lambda x: np.argsort(np.argsort(x))
    return float(np.corrcoef(rank(a), rank(b))[0, 1])


def measure(scene, genomes, replicas: int, seed: int) -> dict:
    """The setting's `replicas`-replica measurement of `genomes`."""
    out = jaxgran.evaluate(genomes, scene, replicas=replicas, seed=seed)
    return {"andness": out.andness, "xorness": out.xorness, "gains": out.gains, "chaotic": out.chaotic,
            "valid": out.valid, "fallback": float(out.retried.mean())}


def costs(scenes: dict, genomes, rounds: int) -> dict:
    """`{name: {"ms_per_eval": best, "median_ms_per_eval": median, "retried": genomes}}`: 1-replica calls
    of `genomes`, every scene compiled first (`retried`: how many genomes that call re-ran over a wider
    table), then `rounds` rounds over all scenes, the order reversed every other round (also
    `benchmarks/contact_models.py`'s timing)."""
    retried = {name: int(jaxgran.evaluate(genomes, scene, replicas=1).retried.sum())
               for name, scene in tqdm.tqdm(scenes.items(), desc="compile", leave=False)}
    walls = {name: [] for name in scenes}
    for r in tqdm.trange(rounds, desc="cost rounds", leave=False):
        for name in (list(scenes) if r % 2 == 0 else list(scenes)[::-1]):
            start = time.perf_counter()
            jaxgran.evaluate(genomes, scenes[name], replicas=1)
            walls[name].append(1e3 * (time.perf_counter() - start) / len(genomes))
    return {name: {"ms_per_eval": min(w), "median_ms_per_eval": float(np.median(w)), "retried": retried[name]}
            for name, w in walls.items()}


def compare(m: dict, exact: dict) -> dict:
    ok = m["valid"] & exact["valid"]
    regular = ~exact["chaotic"] & ok[:, None, None]
    err = np.abs(m["gains"][regular] / exact["gains"][regular] - 1)
    return {"regular_gain_median_rel_error": float(np.median(err)), "regular_gain_worst_rel_error": float(err.max()),
            "regular_cases": int(regular.sum()), "and_spearman": spearman(m["andness"][ok], exact["andness"][ok]),
            "xor_spearman": spearman(m["xorness"][ok], exact["xorness"][ok]), "invalid": int((~m["valid"]).sum()),
            "fallback": float(m["fallback"])}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--samples", type=int, default=500)
    parser.add_argument("--replicas", type=int, default=16)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--only", nargs="+", default=None, metavar="SETTING",
                        help="measure only the settings whose names contain one of these (and the exact path)")
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/speed-accuracy"))
    parser.add_argument("--cost-genomes", type=int, default=64, help="materials per timed call (default 64)")
    parser.add_argument("--cost-rounds", type=int, default=4, help="timed rounds over all settings (default 4)")
    parser.add_argument("--retime", action="store_true", help="measure the costs again")
    args = parser.parse_args()
    config = {"samples": args.samples, "replicas": args.replicas, "seed": args.seed}
    with run_folder.hold(args.out, config) as folder:
        done = run_folder.read_json(args.out / "results.json") if (args.out / "results.json").exists() else {}
        genomes = np.random.default_rng(args.seed).integers(0, 2, (args.samples, EXACT.n_disks))
        cache = args.out / "exact.npz"  # the two exact measurements, which every comparison needs
        if cache.exists():
            with np.load(cache) as saved:
                exact = [{k[2:]: saved[k] for k in saved.files if k.startswith(f"{i}_")} for i in "AB"]
        else:
            exact = [measure(EXACT, genomes, args.replicas, args.seed + 1 + i) for i in range(2)]
            folder.write("exact.npz", lambda f: np.savez(f, **{f"{n}_{k}": v for n, e in zip("AB", exact)
                                                                 for k, v in e.items()}))
        floor = {"and_spearman": spearman(*(e["andness"][exact[0]["valid"] & exact[1]["valid"]] for e in exact)),
                 "xor_spearman": spearman(*(e["xorness"][exact[0]["valid"] & exact[1]["valid"]] for e in exact))}
        done["exact path, seed B (the noise floor)"] = compare(exact[1], exact[0]) | floor
        for i, (name, scene) in enumerate(SETTINGS.items()):
            if name in done or (args.only and not any(o in name for o in args.only)):
                continue
            done[name] = compare(measure(scene, genomes, args.replicas, args.seed + 10 + i), exact[0])
            run_folder.write_json(args.out / "results.json", done)
            print(name, done[name], flush=True)
        run_folder.write_json(args.out / "results.json", done)
        cost_file = args.out / "costs.json"
        timed = {"exact path": EXACT} | {n: s for n, s in SETTINGS.items() if n in done}
        cost = run_folder.read_json(cost_file) if cost_file.exists() and not args.retime else {}
        if set(cost.get("ms", {})) != set(timed):
            cost = {"genomes": args.cost_genomes, "rounds": args.cost_rounds, "devices": len(jax.devices()),
                    "ms": costs(timed, genomes[:args.cost_genomes], args.cost_rounds)}
            run_folder.write_json(cost_file, cost)
        ms = {n: cost["ms"]["exact path"] if n.startswith("exact path") else cost["ms"][n] for n in done}
        for name, r in done.items():
            r.update(ms_per_eval=ms[name]["ms_per_eval"], median_ms_per_eval=ms[name]["median_ms_per_eval"],
                     speedup=cost["ms"]["exact path"]["ms_per_eval"] / ms[name]["ms_per_eval"])
        run_folder.write_json(args.out / "results.json", done)
        within = lambda r: all(r[k] >= floor[k] - TOLERANCE for k in floor)
        candidates = [n for n, r in done.items() if n in SETTINGS and within(r)]
        chosen = min(candidates, key=lambda n: done[n]["ms_per_eval"], default=None)
        lines = [f"{args.samples} random materials, {args.replicas} replicas each, seed {args.seed}; costs: "
                 f"{cost['genomes']} materials, 1 replica, best of {cost['rounds']} rounds (median), {cost['devices']} "
                 f"devices; exact path {ms['exact path, seed B (the noise floor)']['ms_per_eval']:.1f} ms per "
                 f"evaluation; noise floor rho(A, B): AND-ness {floor['and_spearman']:.4f}, XOR-ness "
                 f"{floor['xor_spearman']:.4f}", "",
                 "| setting | ms/eval (median) | speed-up | regular gains: median / worst rel. error | AND-ness rho | "
                 "XOR-ness rho | within 0.01 of the floor | invalid | fallback |", "|" + "---|" * 9]
        for name, r in done.items():
            lines.append(f"| {name} | {r['ms_per_eval']:.1f} ({r['median_ms_per_eval']:.1f}) | {r['speedup']:.2f}x | "
                         f"{r['regular_gain_median_rel_error']:.1e} / {r['regular_gain_worst_rel_error']:.1e} | "
                         f"{r['and_spearman']:.4f} | {r['xor_spearman']:.4f} | {'yes' if within(r) else 'no'} | "
                         f"{r['invalid']} | {100 * r['fallback']:.1f}% |")
        lines += ["", f"Cheapest setting within {TOLERANCE} of the floor on both: "
                  + (f"{chosen} ({done[chosen]['speedup']:.2f}x)" if chosen else "none")]
        table = "\n".join(lines)
        folder.write("table.md", lambda f: f.write((table + "\n").encode()))
        print(table)

        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
        for j, (name, r) in enumerate(done.items()):
            ax.scatter(r["speedup"], min(r["and_spearman"], r["xor_spearman"]), color=f"C{j % 10}",
                       marker="os^D"[j // 10], label=name)
        ax.axhline(min(floor.values()), color="k", ls=":", label="noise floor (worse of the two)")
        ax.axhline(min(floor.values()) - TOLERANCE, color="0.5", ls="--", label=f"floor - {TOLERANCE}")
        ax.set_xlabel("speed-up against the exact path (per evaluation)")
        ax.set_ylabel("rank agreement with the exact path\n(Spearman rho, worse of AND-ness and XOR-ness)")
        ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1, 0.5))
        folder.write("time_vs_rank.png", lambda f: fig.savefig(f, dpi=120, format="png"))


if __name__ == "__main__":
    main()
