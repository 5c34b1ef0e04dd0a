"""Searches as runs: each one a run folder (`run_folder`: lock, atomic files, resume, provenance) that
samples, scores and confirms through `jaxgran.search.objectives` and `jaxgran.search.confirm`:
`experiment` (NSGA-II runs, the paper's), `random_search`, `gradient_run`, `polycomputing` (AFPO, GECCO
2023), `paper` (the GECCO 2022 reproduction, all of them in order)."""
