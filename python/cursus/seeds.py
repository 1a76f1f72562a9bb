"""Seed derivation, exactly as the Rust side does it (common/src/rng.rs, common/src/evaluation.rs).

The coordinator gives each node a 64-bit seed; the evaluation protocol derives one seed per use:
training on configuration i of the appended task gets `mix_seed(seed, 1 + i)` (external tasks have
one configuration: `mix_seed(seed, 1)`), scoring on target training task j gets
`mix_seed(mix_seed(seed, 1000), j)`. With K scorings (the job's `score_seeds`, design.md §5.1),
scoring k on target training task j gets `mix_seed(mix_seed(seed, 1000 + k * 2^32), j)`: scoring 0 is
the single scoring's seed. All arithmetic is modulo 2^64.
"""

from __future__ import annotations

MASK = (1 << 64) - 1


def splitmix64(state: int) -> tuple[int, int]:
    """One SplitMix64 step: the advanced state and the well-mixed output."""
    state = (state + 0x9E3779B97F4A7C15) & MASK
    z = state
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
    return state, z ^ (z >> 31)


def mix_seed(seed: int, value: int) -> int:
    """Mixes `value` into `seed` (order-sensitive), for deriving child seeds."""
    _, mixed = splitmix64((seed ^ ((value * 0xD6E8FEB86659FD93) & MASK)) & MASK)
    return mixed


def configuration_seed(node_seed: int, index: int = 0) -> int:
    """The seed of training on configuration `index` of the node's appended task."""
    return mix_seed(node_seed, 1 + index)


def target_seed(node_seed: int, index: int) -> int:
    """The seed of scoring on target training task `index` (from a fresh copy of the child): the
    seed of scoring 0, `scoring_seed(node_seed, 0, index)`."""
    return scoring_seed(node_seed, 0, index)


def scoring_seed(node_seed: int, k: int, index: int) -> int:
    """The seed of scoring `k` (from 0, of the job's `score_seeds`) on target training task `index`:
    `mix_seed(mix_seed(node_seed, 1000 + k * 2^32), index)` (common/src/evaluation.rs `scoring_seed`)."""
    return mix_seed(mix_seed(node_seed, (1000 + (k << 32)) & MASK), index)
