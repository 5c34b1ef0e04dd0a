"""Logic gates as data, and how well a material computes one.

A material computes with gains: each input is either driven (bit 1) or clamped at rest (bit 0), and the
output's gain at a frequency is high or low. Case `"ab"` drives input disk `Scene.input_disks[0]` when
`a == 1` and `Scene.input_disks[1]` when `b == 1`. Case `"00"` drives nothing, so it is never simulated
and carries no gain: a gate is judged on the three driven cases, in the order `CASES`.

`gateness(gains, table)` generalises the paper's objectives: the mean gain of the driven cases whose
output must be 1 over the mean gain of those whose output must be 0 (AND-ness and XOR-ness of SPEC.md
section 6). Tables whose driven cases all read the same bit (OR, NOR) cannot be told apart by gain
ratios and are refused; NAND reads like XOR and XNOR like AND on the driven cases. A_NOT_B and B_NOT_A
(inhibition) need a material that tells its two inputs apart.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

Array = jax.Array

CASES = ("11", "10", "01")

TRUTH_TABLES = {
    "AND": {"00": 0, "01": 0, "10": 0, "11": 1},
    "OR": {"00": 0, "01": 1, "10": 1, "11": 1},
    "XOR": {"00": 0, "01": 1, "10": 1, "11": 0},
    "NAND": {"00": 1, "01": 1, "10": 1, "11": 0},
    "NOR": {"00": 1, "01": 0, "10": 0, "11": 0},
    "XNOR": {"00": 1, "01": 0, "10": 0, "11": 1},
    "A_NOT_B": {"00": 0, "01": 0, "10": 1, "11": 0},  # a AND NOT b (inhibition): only input a driven
    "B_NOT_A": {"00": 0, "01": 1, "10": 0, "11": 0},
}


def truth_table(gate) -> dict:
    """A truth table from a gate name (`TRUTH_TABLES`) or a dict `{"00": 0|1, "01": ..., ...}`."""
    table = TRUTH_TABLES.get(gate.upper()) if isinstance(gate, str) else gate
    if table is None:
        raise ValueError(f"gate must be one of {sorted(TRUTH_TABLES)} or a truth table, got {gate!r}")
    if set(table) != {"00", "01", "10", "11"} or any(v not in (0, 1) for v in table.values()):
        raise ValueError(f"a truth table maps each of '00', '01', '10', '11' to 0 or 1, got {table!r}")
    return table


def gateness(gains: Array, gate) -> Array:
    """How well gains `[..., 3]` (cases `CASES`) realise `gate`: mean(1-cases) / mean(0-cases)."""
    table = truth_table(gate)
    high = np.array([table[c] == 1 for c in CASES])
    if high.all() or not high.any():
        raise ValueError(f"gate {gate!r} reads the same bit in every driven case {CASES}; gain ratios "
                         "cannot distinguish it (case '00' is never driven)")
    mean = lambda m: jnp.sum(jnp.where(m, gains, 0.0), axis=-1) / jnp.sum(m)
    return mean(high) / mean(~high)


def andness(gains: Array) -> Array:
    """`G11 / ((G10 + G01)/2)` from gains `[..., 3]`."""
    return gateness(gains, "AND")


def xorness(gains: Array) -> Array:
    """`((G10 + G01)/2) / G11` from gains `[..., 3]`."""
    return gateness(gains, "XOR")
