"""The search algorithms, pure JAX functions over fixed shapes (jittable, `init/ask/tell` or steps):
`nsga2` (binary NSGA-II, the paper's), `afpo` (age-fitness Pareto optimisation, GECCO 2023), `real_coded`
(SBX and polynomial mutation), `cmaes` (evosax's CMA-ES), `gradient` (optax steps through the simulator),
`hypervolume`. They know nothing of files or of the simulator's scenes."""
