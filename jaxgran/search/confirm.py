"""Confirmation: a search's final designs re-measured with fresh replicas, the numbers a result reports.

A search selects on its own measurements, so the designs it keeps are, by selection, the lucky ones
(the winner's curse: docs/search.md). Every search here ends by measuring its final front (or designs)
again with `replicas` replicas that it never saw: another `seed`, replica indices from 1 (replica 0, the
unperturbed run a search may have measured, is excluded). The record of a design is exactly what

    jaxgran.evaluate(genome, scene, replicas=R, seed=S, first_replica=1)

gives for it (for the gain measure; `multifunction.respond` with the same settings for contrasts), bit
for bit, alone or in any batch, with `R` the record's own `replicas`.

That `R` is `replicas` for every design (the default), or, adaptive, `FEW` for a design that needs no
more and `replicas` for the others, decided per design (not per case, so that a record keeps one
`replicas`) before its record is computed:

- `"spread"`: `FEW` replicas of every design first; a design that is sound and regular in every case
  on them (`measurement.replica_summary`'s chaos rule) is done, the others get replicas `FEW + 1 ...
  replicas` more (replicas never run twice);
- `"tangent"`: one tangent run per case (`jaxgran.tangent.flags`, direction seeded by `seed`); a
  design that is sound with no case flagged chaotic gets `FEW` replicas, the others `replicas`. Not for
  contrasts (superposed tones; the tangent runs each tone alone).

docs/chaos.md measures what each saves on the paper's fronts (benchmarks/adaptive_confirm.py).
"""

from __future__ import annotations

import numpy as np

from jaxgran import measurement, tangent
from jaxgran.search.algorithms.hypervolume import hypervolume
from jaxgran.search.objectives import Objective

REPLICAS = 16  # the default of every search's `--confirm`
SEED_OFFSET = 10_000  # confirmation seed = the search's seed + this, unless given
FEW = 2  # replicas of a design an adaptive confirmation finds regular: the fewest with a standard error
ADAPTIVE = (None, "spread", "tangent")  # how a confirmation decides which designs get all its replicas


def check_adaptive(adaptive, measure: str = "gain") -> None:
    """Refuse an adaptive setting that is not one of `ADAPTIVE`, or `"tangent"` for a contrast."""
    if adaptive not in ADAPTIVE or (adaptive == "tangent" and measure == "contrast"):
        raise ValueError(f"confirm adaptive must be one of {ADAPTIVE} ('tangent' not for measure 'contrast': its "
                         f"tones are superposed), got {adaptive!r} for measure {measure!r}")


def settle(config: dict) -> dict:
    """A search's confirmation settings, checked and filled in (in place; returns `config`): `confirm`,
    the fresh replicas (an integer >= 2, for a standard error), `confirm_seed`, their seed (default
    the search's `seed` + `SEED_OFFSET`; never the search's own seed), and `confirm_adaptive` where the
    search has it (`ADAPTIVE`; absent or None: every design `confirm` replicas)."""
    if not isinstance(config["confirm"], int) or config["confirm"] < 2:
        raise ValueError(f"confirm must be an integer >= 2 (replicas, for a standard error), got {config['confirm']!r}")
    check_adaptive(config.get("confirm_adaptive"), config.get("measure", "gain"))
    if config["confirm_seed"] is None:
        config["confirm_seed"] = config["seed"] + SEED_OFFSET
    if config["confirm_seed"] == config["seed"]:
        raise ValueError(f"confirm_seed must differ from seed ({config['seed']}): confirmation needs replicas "
                         "the search never saw")
    return config


def confirm(genomes: np.ndarray, scene, objective: Objective, replicas: int = REPLICAS,
            seed: int = SEED_OFFSET, adaptive: str | None = None) -> list[dict]:
    """The confirmed record of each genome of `genomes [G, N]`, one dict each: the objectives' replica
    means (`None` where the design is invalid on its fresh replicas), their standard errors
    (`<name>_sem`), `valid`, `chaotic` (`[F][K]` bools, per frequency and case, as the command line's
    JSON), `replicas` and `seed`. A genome given more than once is simulated once. `adaptive`
    (`ADAPTIVE`): None, every design `replicas` replicas; `"spread"` or `"tangent"`, `FEW` for the
    designs that need no more (the module's docstring)."""
    if not isinstance(replicas, int) or replicas < 2:
        raise ValueError(f"confirmation replicas must be an integer >= 2 (a standard error), got {replicas!r}")
    check_adaptive(adaptive, objective.measure)
    genomes = np.asarray(genomes, np.int8).reshape(-1, scene.n_disks)
    if len(genomes) == 0:
        return []
    genomes, copies = np.unique(genomes, axis=0, return_inverse=True)
    sample = lambda i, r, first: objective.sample(genomes[i], scene, r, first_replica=first, seed=seed)
    everyone, few = np.arange(len(genomes)), min(FEW, replicas)
    if adaptive is None:
        parts = [(everyone, *sample(everyone, replicas, 1))]
    elif adaptive == "spread":
        values, sound = sample(everyone, few, 1)
        many = (~sound | _chaotic(values, scene).any((1, 2))) & (replicas > few)
        parts = [(everyone[~many], values[~many], sound[~many])]
        if many.any():
            more, more_sound = sample(everyone[many], replicas - few, 1 + few)
            parts.append((everyone[many], np.concatenate([values[many], more], 1), sound[many] & more_sound))
    else:
        flags = tangent.flags(genomes, scene, seed)
        many = ~flags.sound | flags.chaotic.any((1, 2))
        parts = [(everyone[i], *sample(everyone[i], r, 1)) for i, r in ((~many, few), (many, replicas)) if i.any()]
    names, records = objective.names(scene), [None] * len(genomes)
    for i, values, sound in (p for p in parts if len(p[0])):
        f, sem = objective.score(values, sound)
        for j, fi, si, ci in zip(i, f, sem, _chaotic(values, scene)):
            records[j] = record(dict(zip(names, fi)), dict(zip(names, si)), np.isfinite(fi).all(), ci,
                                values.shape[1], seed)
    return [dict(records[c]) for c in copies.reshape(-1)]


def _chaotic(values: np.ndarray, scene) -> np.ndarray:
    """`[G, F, K]` the replica chaos flag of replica samples `values [G, R, F, K]` (R >= 2)."""
    return measurement.replica_summary(values, 1, measurement.chaos_floor(scene)).chaotic


def record(values: dict, sems: dict, valid, chaotic, replicas: int, seed: int) -> dict:
    """The confirmed record of one design, as every search writes it (strict JSON): each objective of
    `values` (name -> a number, or a dict of numbers per frequency) under its name, its standard error
    of `sems` (the same names) as `<name>_sem`, None where the design is not `valid` or a number is not
    finite (a standard error of one replica); `valid`; `chaotic` (`[F][K]` bools per frequency and
    case `measurement.case_names(K)`, None for one replica); the `replicas` and `seed` it was measured
    with."""
    def number(v):
        if isinstance(v, dict):
            return {k: number(x) for k, x in v.items()}
        return float(v) if valid and np.isfinite(v) else None

    return {**{n: number(v) for n, v in values.items()}, **{f"{n}_sem": number(e) for n, e in sems.items()},
            "valid": bool(valid), "chaotic": None if chaotic is None else np.asarray(chaotic).tolist(),
            "replicas": replicas, "seed": seed}


def weakest(record: dict, names) -> float:
    """The smallest confirmed objective of `record` over `names`, `-inf` where the record is invalid: a
    design that must do all of them (the half adder's min(carry, sum) contrast) is as good as this."""
    return min(record[n] for n in names) if record["valid"] else -np.inf


def values(records: list[dict], names) -> np.ndarray:
    """`[n, M]` confirmed objectives of `records`, `-inf` where a design is invalid (so a hypervolume
    counts it for nothing)."""
    f = [[r[n] if r["valid"] else -np.inf for n in names] for r in records]
    return np.array(f, float).reshape(len(records), len(names))


def hypervolumes(records: list[dict], groups: np.ndarray, n_groups: int, names, reference=0.0) -> list[float]:
    """The confirmed hypervolume of each group `0 .. n_groups-1` (a run, a seed) of `records`, whose
    group is `groups [n]`: a group with no valid design has hypervolume 0, it does not drop out."""
    f = values(records, names)
    groups = np.asarray(groups, int).reshape(-1)
    return [hypervolume(f[groups == g], reference) for g in range(n_groups)]


def summary(per_run: list[float]) -> dict:
    """Mean and sample std (ddof=1; NaN-free: 0 for a single run) of per-run hypervolumes."""
    a = np.asarray(per_run, float)
    return {"per_run": a.tolist(), "mean": float(a.mean()), "std": float(a.std(ddof=1)) if len(a) > 1 else 0.0}
