"""Searches over materials, in two parts and what they share.

- `algorithms`: the search algorithms, pure JAX functions over fixed shapes (`nsga2`, `afpo`,
  `real_coded`, `cmaes`, `gradient`, `hypervolume`).
- `runs`: the searches as resumable run folders and their I/O (`run_folder`, `experiment`,
  `random_search`, `gradient_run`, `polycomputing`, `paper`).
- Shared by both: `objectives` (what a search maximises: gate-ness or contrast per frequency, and which
  materials are valid) and `confirm` (fresh replicas for every final design).
"""
