"""Fixed batches: a set of trials in chunks of one compiled shape (the last chunk padded), NumPy out."""

from __future__ import annotations

import dataclasses
import math

import jax
import numpy as np
from tqdm.auto import tqdm

from mjx_push.engine import sharding


def concat_trees(trees):
    """Pytrees of batched arrays joined along the batch axis, as NumPy arrays."""
    return jax.tree.map(lambda *xs: np.concatenate(xs, 0), *trees)


def take(tree, idx):
    """Rows ``idx`` of every leaf of ``tree``, as NumPy arrays."""
    return jax.tree.map(lambda x: np.asarray(x)[idx], tree)


def padded(params, chunk: int):
    """``params`` padded to a multiple of ``chunk`` trials by repeating the last one (one shape, one compile)."""
    n = int(np.shape(params.T_start)[0])
    return take(params, np.minimum(np.arange(math.ceil(n / chunk) * chunk), n - 1))


def run_chunks(
    fn,
    model,
    prisms,
    params,
    chunk: int,
    n: int,
    extra=None,
    progress: bool = True,
    desc: str = "trials",
    shard: bool = False,
):
    """The first ``n`` trials of ``params`` through ``fn`` in chunks of ``chunk``: NumPy ``(results, records)``.

    ``shard``: split each chunk over every local device (``fn`` must be jitted, not AOT-compiled).
    """
    if shard:
        fn = sharding.cached_sharded_batch_fn(fn)
    results, records = [], []
    bar = tqdm(total=n, desc=desc, unit="trial", disable=not progress, leave=False)
    for i in range(math.ceil(n / chunk)):
        idx = np.minimum(np.arange(i * chunk, (i + 1) * chunk), int(np.shape(params.T_start)[0]) - 1)
        r, rec = fn(model, prisms, jax.tree.map(lambda x, idx=idx: x[idx], params), extra)
        keep = min(chunk, n - i * chunk)
        results.append(jax.tree.map(lambda x, keep=keep: np.asarray(x)[:keep], r))
        records.append(jax.tree.map(lambda x, keep=keep: np.asarray(x)[:keep], rec))
        bar.update(keep)
    bar.close()
    return dataclasses.asdict(concat_trees(results)), dataclasses.asdict(concat_trees(records))
