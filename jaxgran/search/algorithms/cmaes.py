"""Gradient-free baseline on the relaxed objective: evosax's CMA-ES over the logits of `s`.

The same problem as the gradient designs (`gradient`): for each weight `a`, maximise
`a*log(AND-ness) + (1-a)*log(XOR-ness)` of continuous materials `s = sigmoid(theta)` minus the same
annealed binarising penalty; the best mean is rounded and polished by exact bit flips. One CMA-ES per
weight, all advanced together: every generation evaluates `designs x population` materials in one call.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from evosax.algorithms import CMA_ES

from jaxgran.scene import Scene
from jaxgran.search.algorithms import gradient


def search(key: jax.Array, scene: Scene, weights: np.ndarray, generations: int, population: int = 12,
           penalty: float = 1.0, std_init: float = 1.0):
    """Returns `(rounded genomes [B, N], relaxed objectives of the final means [B, 2], forward
    evaluations used)`. evosax minimises, so the fitness is the negated scalarised objective."""
    b, n = len(weights), scene.n_disks
    strategy = CMA_ES(population_size=population, solution=jnp.zeros(n))
    params = strategy.default_params.replace(std_init=std_init)
    keys = jax.random.split(key, b)
    state = jax.vmap(strategy.init, (0, None, None))(keys, jnp.zeros(n), params)
    ask = jax.jit(jax.vmap(strategy.ask, (0, 0, None)))
    tell = jax.jit(jax.vmap(strategy.tell, (0, 0, 0, 0, None)))
    w = np.repeat(np.asarray(weights), population, axis=0)
    for g in range(generations):
        keys = jax.vmap(lambda k: jax.random.fold_in(k, g))(keys)
        theta, state = ask(keys, state, params)  # [B, population, N]
        s = jax.nn.sigmoid(theta).reshape(-1, n)
        out = gradient.objectives(s, scene)
        ramp = penalty * min(1.0, g / max(1, generations - 1))
        score = np.sum(w * np.asarray(out.value), -1) - ramp * np.sum(4 * s * (1 - s), -1)
        fitness = np.where(np.asarray(out.ok) & np.isfinite(score), -score, np.inf).reshape(b, population)
        state, _ = tell(keys, theta, jnp.asarray(fitness), state, params)
    s_final = jax.nn.sigmoid(state.mean)
    final = np.asarray(gradient.objectives(s_final, scene).value)
    return (np.asarray(s_final) > 0.5).astype(np.int8), final, generations * b * population + b
