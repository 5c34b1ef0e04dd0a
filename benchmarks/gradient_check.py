"""Where gradients of the relaxed objectives stop being informative (float64, physical model).

    python benchmarks/gradient_check.py [--points 16] [--seed 0] [--steps 2000 5000 10000]

At random interior materials `s` (each disk's stiffness fraction uniform in [0.2, 0.8]) and random unit
directions `v`, the autodiff directional derivative `grad f . v` of each log-objective is compared
with central differences `(f(s + h v) - f(s - h v)) / 2h`. Small `h` checks that the gradient is
right; `h = 1e-2` is the scale of one optimiser step (Adam moves a logit by ~0.1, `s` by ~0.025), and
there the comparison says whether the gradient predicts what a step does. Also prints the gradient's
norm (chaotic materials have huge ones). What a gradient costs: `benchmarks/gradient_cost.py`.
"""

import argparse

import numpy as np

import jaxgran

jaxgran.configure()  # float64, JAXGRAN_CPU_DEVICES or one CPU device per core: before JAX starts
from jaxgran.search.algorithms import gradient  # noqa: E402

H = (1e-2, 1e-3, 1e-4, 1e-6)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--points", type=int, default=16)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--steps", type=int, nargs="+", default=[2000, 5000, 10000])
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    s = rng.uniform(0.2, 0.8, (args.points, 30))
    v = rng.normal(size=s.shape)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    print("| steps | objective | " + " | ".join(f"h={h:g}: median / worst rel. error" for h in H)
          + " | share informative at h=1e-2 (error < 0.1) | median / max gradient norm |")
    print("|" + "---|" * (len(H) + 4))
    for steps in args.steps:
        scene = jaxgran.physical(steps=steps, record_start=steps // 2)
        grad_fn = gradient.scalarised_grad_fn(scene)
        f = lambda x: np.asarray(gradient.objectives(x, scene).value)
        for m, name in enumerate(("log AND-ness", "log XOR-ness")):
            w = np.zeros((args.points, 2))
            w[:, m] = 1
            grad = np.asarray(grad_fn(s, w)[1])
            ad = np.sum(grad * v, axis=1)
            cells, informative = [], None
            for h in H:
                fd = (f(s + h * v)[:, m] - f(s - h * v)[:, m]) / (2 * h)
                err = np.abs(fd - ad) / np.maximum(np.abs(ad), 1e-12)
                cells.append(f"{np.median(err):.1e} / {err.max():.1e}")
                if h == 1e-2:
                    informative = float(np.mean(err < 0.1))
            norm = np.linalg.norm(grad, axis=1)
            print(f"| {steps} | {name} | " + " | ".join(cells) + f" | {informative:.2f} | "
                  f"{np.median(norm):.2g} / {norm.max():.2g} |", flush=True)


if __name__ == "__main__":
    main()
