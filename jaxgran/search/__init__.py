"""Searches over materials.

The algorithms, pure JAX functions over fixed shapes: `nsga2` (binary NSGA-II, the paper's), `real_coded`
(its SBX and polynomial-mutation operators), `afpo` (age-fitness Pareto optimisation, GECCO 2023),
`cmaes` (evosax's CMA-ES), `gradient` (optax steps through the simulator), `hypervolume`.
What they optimise: `objectives` (gate-ness or contrast per frequency, validity), `confirm` (fresh
replicas for every final design). The runs and their I/O: `run_folder` (lock, atomic files, resume,
provenance), `experiment` (NSGA-II runs), `random_search`, `gradient_run`, `polycomputing`, `paper`
(the GECCO 2022 reproduction).
"""
