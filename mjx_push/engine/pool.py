"""Continuous batching of push trials: a fixed number of slots, each refilled with the next trial as its trial ends.

A batch of :func:`trial.run_trial` plays every trial for ``max_moves`` moves (an
ended trial is frozen, not skipped), so a batch costs ``batch x max_moves``
moves however early its trials stop. Most trials reach the target in well under
the budget (Experiment 1: ~125 of 300 moves), so most of that work is spent on
frozen trials. A pool instead runs ``slots`` trials side by side, one
:func:`trial.move` per slot per iteration, and hands a slot whose trial has just
ended the next unstarted trial. Its cost is the moves the trials actually take,
plus a tail while the last trials finish.

The pool is the same physics and controller as the batch: each trial's result,
and each of its active move records, equals what :func:`trial.run_trial` gives
(``tests/test_pool.py``), whatever the number of slots. Records of moves after
a trial ended are zero with ``active`` False (a batch repeats the frozen state
there); every consumer masks them by ``active``.

The loop is jitted ``lax.scan`` chunks of ``chunk_moves`` iterations (the first chunk settles every
trial first, so one program holds the settle and the move, as a batch's does); the host
checks one flag between chunks (all trials done) and draws the progress bar.
Everything stays on one device.
"""

from __future__ import annotations

import collections
import dataclasses
import math
import time
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from mujoco import mjx
from tqdm.auto import tqdm

from mjx_push import contact, trial
from mjx_push.engine import store as program_store

#: Iterations per jitted chunk: a host check (and progress) every this many moves.
DEFAULT_CHUNK_MOVES = 25


@struct.dataclass
class PoolState:
    """The pool between chunks: the slots' trials, the unstarted trials' initial states, and the finished results."""

    carry: trial.TrialState  # (slots, ...) the trial running in each slot
    params: trial.TrialParams  # (slots, ...) its inputs
    slot_trial: jax.Array  # (slots,) int32 index of each slot's trial; n_trials for an empty slot
    next_trial: jax.Array  # () int32 the next trial to start
    pending: trial.TrialState  # (n_trials, ...) every trial's state before its first move
    results: trial.TrialResult  # (n_trials, ...) valid where ``done``
    records: trial.MoveRecord | None  # (n_trials, max_moves, ...), or None when not kept
    done: jax.Array  # (n_trials,) bool
    iterations: jax.Array  # () int32 pool iterations played (each is one move of every slot)


def _where_rows(mask, new, old):
    """``new`` where ``mask`` (one bool per leading row), else ``old``, leaf by leaf."""
    return jax.tree.map(lambda a, b: jnp.where(mask.reshape(mask.shape + (1,) * (a.ndim - 1)), a, b), new, old)


@dataclasses.dataclass(frozen=True)
class Pool:
    """A compiled-on-first-use pool for one scene and trial config.

    ``perceive_factory(extra, params, prisms)`` is :func:`trial.make_batch_fn`'s (the CNN in the loop); the
    controller follows the gains' type, as in a batch.
    """

    scene: trial.SceneStatic
    cfg: trial.TrialConfig
    slots: int
    chunk_moves: int = DEFAULT_CHUNK_MOVES
    keep_records: bool = True
    perceive_factory: Callable | None = None

    def __post_init__(self):
        if not (isinstance(self.slots, int) and self.slots >= 1):
            raise ValueError(f"Pool.slots: must be an integer >= 1, got {self.slots!r}")
        if not (isinstance(self.chunk_moves, int) and self.chunk_moves >= 1):
            raise ValueError(f"Pool.chunk_moves: must be an integer >= 1, got {self.chunk_moves!r}")

    # --- one trial in one slot ------------------------------------------------------------------------------

    def _slot_move(self, model, prisms, extra, p, c):
        mp = trial.trial_model(model, self.scene, p)
        prisms = trial.trial_prisms(prisms, p)
        perceive = trial.default_perceive(p) if self.perceive_factory is None else self.perceive_factory(extra, p, prisms)
        return trial.move(mp, self.scene, prisms, p, self.cfg, perceive, c)

    def _settled(self, model, p, c):
        """A trial's state before its first move: the object placed and the physics settled."""
        return c.replace(data=trial.initial_data(trial.trial_model(model, self.scene, p), self.scene, p, self.cfg))

    # --- the pool -------------------------------------------------------------------------------------------

    def _init(self, model: mjx.Model, prisms: contact.PrismSet, params: trial.TrialParams, extra) -> PoolState:
        """The state before the first chunk, without physics (the first chunk settles every trial: one program
        holds the settle and the move, as a batch's does, so the pool compiles no more than a batch)."""
        n = params.T_start.shape[0]
        s = self.slots
        dtype = params.T_start.dtype
        data = mjx.make_data(model)
        unsettled = jax.vmap(lambda p: trial.start_state(data, p))(params)
        first = jnp.minimum(jnp.arange(s), n - 1)
        take = lambda x: x[first]  # noqa: E731
        empty = jnp.arange(s) >= n
        records = trial.MoveRecord.zeros((n, self.cfg.max_moves), dtype) if self.keep_records else None
        return PoolState(
            carry=jax.tree.map(take, unsettled),
            params=jax.tree.map(take, params),
            slot_trial=jnp.where(empty, n, jnp.arange(s)).astype(jnp.int32),
            next_trial=jnp.array(min(s, n), jnp.int32),
            pending=unsettled,
            results=trial.TrialResult.zeros((n,), dtype),
            records=records,
            done=jnp.zeros(n, bool),
            iterations=jnp.array(0, jnp.int32),
        )

    def _start(self, model, params, st: PoolState) -> PoolState:
        """Settle every trial and put the first ones into the slots (empty slots: ended, so they stay frozen)."""
        n = st.done.shape[0]
        pending = jax.vmap(self._settled, in_axes=(None, 0, 0))(model, params, st.pending)
        carry = jax.tree.map(lambda x: x[jnp.minimum(st.slot_trial, n - 1)], pending)
        carry = carry.replace(status=jnp.where(st.slot_trial >= n, trial.MAX_MOVES, carry.status))
        return st.replace(carry=carry, pending=pending)

    def _iterate(self, model, prisms, params, extra, st: PoolState) -> PoolState:
        n = st.done.shape[0]
        all_done = jnp.all(st.done)

        def moved(_):
            return jax.vmap(self._slot_move, in_axes=(None, None, None, 0, 0))(model, prisms, extra, st.params,
                                                                                st.carry)

        def frozen(_):  # every trial is done: a move would change nothing (the host runs chunks ahead)
            return st.carry, trial.MoveRecord.zeros((self.slots,), st.params.T_start.dtype)

        new, rec = jax.lax.cond(all_done, frozen, moved, None)
        active = rec.active
        records = st.records
        if records is not None:
            tid = jnp.where(active, st.slot_trial, n)
            k = st.carry.moves
            records = jax.tree.map(lambda buf, r: buf.at[tid, k].set(r, mode="drop"), records, rec)
        ended = active & (new.status != trial.RUNNING)
        eid = jnp.where(ended, st.slot_trial, n)
        res = jax.vmap(lambda c: trial.trial_result(c, self.scene))(new)
        results = jax.tree.map(lambda buf, r: buf.at[eid].set(r, mode="drop"), st.results, res)
        # Refill the slots whose trial just ended with the next trials, in slot order.
        nid = st.next_trial + jnp.cumsum(ended) - 1
        start = ended & (nid < n)
        take = jnp.clip(nid, 0, n - 1)
        gather = lambda x: x[take]  # noqa: E731
        return PoolState(
            carry=_where_rows(start, jax.tree.map(gather, st.pending), new),
            params=_where_rows(start, jax.tree.map(gather, params), st.params),
            slot_trial=jnp.where(ended, jnp.where(start, nid, n), st.slot_trial).astype(jnp.int32),
            next_trial=jnp.minimum(st.next_trial + ended.sum(), n).astype(jnp.int32),
            pending=st.pending,
            results=results,
            records=records,
            done=st.done.at[eid].set(True, mode="drop"),
            iterations=st.iterations + jnp.where(all_done, 0, 1).astype(jnp.int32),
        )

    def _advance(self, model, prisms, params, extra, st: PoolState) -> PoolState:
        st = jax.lax.cond(st.iterations == 0, lambda s: self._start(model, params, s), lambda s: s, st)

        def body(s, _):
            return self._iterate(model, prisms, params, extra, s), None

        st, _ = jax.lax.scan(body, st, None, length=self.chunk_moves)
        return st

    @property
    def init_fn(self):
        return _jitted(self, "_init")

    @property
    def advance_fn(self):
        return _jitted(self, "_advance")

    def max_iterations(self, n_trials: int) -> int:
        """An upper bound on the iterations ``n_trials`` need (each slot plays at most ``max_moves`` per trial)."""
        return math.ceil(n_trials / self.slots) * self.cfg.max_moves + self.cfg.max_moves

    def compile(self, model, prisms, params, extra=None, store: bool = True) -> "CompiledPool":
        """Ahead-of-time compile for ``params``' shapes (e.g. on a worker thread while another object runs).

        With ``store`` (and the compile cache on), both programs come from :mod:`mjx_push.engine.store` where a
        run before stored them, checked in the background: see :meth:`CompiledPool.confirmed`."""
        a_init = (model, prisms, params, extra)
        init = program_store.load_or_compile("mjx_push.engine.pool.init", self, a_init,
                                             lambda: self.init_fn.lower(*a_init), use_store=store)
        a_adv = (*a_init, init.compiled.out_info)
        adv = program_store.load_or_compile("mjx_push.engine.pool.advance", self, a_adv,
                                            lambda: self.advance_fn.lower(*a_adv), use_store=store)
        return CompiledPool(self, init.compiled, adv.compiled, (init, adv))


_JIT_CACHE: dict = {}


def _jitted(pool: Pool, name: str):
    key = (pool, name)
    if key not in _JIT_CACHE:
        # The state is donated to the next chunk where the backend can reuse buffers (not on a CPU).
        donate = (4,) if name == "_advance" and jax.default_backend() != "cpu" else ()
        _JIT_CACHE[key] = jax.jit(getattr(pool, name), donate_argnums=donate)
    return _JIT_CACHE[key]


@dataclasses.dataclass(frozen=True)
class CompiledPool:
    """A :class:`Pool` compiled for one set of shapes (:meth:`Pool.compile`)."""

    pool: Pool
    init_fn: Callable
    advance_fn: Callable
    programs: tuple = ()  # the program_store.Program of each, when compiled through the store

    @property
    def source(self) -> str:
        """``stored`` when both programs came from the store, else ``compiled``."""
        return "stored" if self.programs and all(p.source == "stored" for p in self.programs) else "compiled"

    def start_checks(self) -> None:
        """Start checking stored programs in the background (:func:`run` does, once the first chunk runs)."""
        for p in self.programs:
            p.start_check()

    def confirmed(self) -> bool:
        """Whether stored programs are the ones tracing gives now (waits for their checks): results of an
        unconfirmed pool must be thrown away and the pool compiled again."""
        return all([p.confirmed() for p in self.programs])


@jax.jit
def _progress(st: PoolState):
    """Finished trials and iterations played: two scalars for the host."""
    return st.done.sum(), st.iterations


#: Chunks dispatched ahead of the one the host reads, so that the device has work queued while the host reads
#: the trials' progress.
RUN_AHEAD_CHUNKS = 2


def run(pool: Pool | CompiledPool, model, prisms, params: trial.TrialParams, extra=None, progress: bool = True,
        desc: str = "trials", ahead: int = RUN_AHEAD_CHUNKS):
    """Run every trial of ``params`` through ``pool``; returns NumPy ``(results, records, stats)`` dicts.

    ``ahead`` (>= 1) chunks run ahead of the host's read of the trials' progress (:data:`RUN_AHEAD_CHUNKS`); the
    chunks queued past the last trial's end are skipped on the device.

    ``records`` is empty when the pool keeps none. ``stats``: ``iterations`` (pool moves played),
    ``slot_moves`` (iterations x slots), ``trial_moves`` (moves the trials took), ``utilisation``
    (their ratio: the share of slot-moves that advanced a running trial), ``chunk_moves`` and ``chunk_s``
    (seconds from one chunk's result to the next's: with chunks queued, each chunk's time on the device; the first
    includes the set-up of the slots).
    """
    n = int(params.T_start.shape[0])
    if n < 1:
        raise ValueError("pool.run: params holds no trials")
    if not (isinstance(ahead, int) and ahead >= 1):
        raise ValueError(f"pool.run: ahead must be an integer >= 1 (chunks queued ahead of the host), got {ahead!r}")
    params = jax.device_put(params)  # once, not with every chunk's call
    base = pool.pool if isinstance(pool, CompiledPool) else pool
    st = pool.init_fn(model, prisms, params, extra)
    limit = base.max_iterations(n) + base.chunk_moves
    bar = tqdm(total=n, desc=desc, unit="trial", disable=not progress, leave=False)
    finished = 0
    iterations = 0
    # ``ahead`` chunks run ahead of the host's read of their progress. The chunks after the last trial ends are
    # skipped on the device (``_advance``), so they cost almost nothing.
    pending = collections.deque()
    st = pool.advance_fn(model, prisms, params, extra, st)
    for _ in range(ahead - 1):
        pending.append(_progress(st))  # read before ``st`` is donated to the next chunk
        st = pool.advance_fn(model, prisms, params, extra, st)
    if isinstance(pool, CompiledPool):
        pool.start_checks()
    chunk_s = []  # seconds between the host's reads of successive chunks: each chunk's time on the device
    t_read = time.perf_counter()
    while True:
        pending.append(_progress(st))
        st = pool.advance_fn(model, prisms, params, extra, st)
        done, its = pending.popleft()
        iterations = int(its)
        now = int(done)
        t = time.perf_counter()
        chunk_s.append(round(t - t_read, 3))
        t_read = t
        bar.update(now - finished)
        finished = now
        if finished == n:
            break
        if iterations > limit:
            bar.close()
            raise RuntimeError(f"pool: {n - finished} of {n} trials unfinished after {iterations} iterations "
                               f"(bound {limit}); a trial cannot run past max_moves, so this is a bug")
    bar.close()
    results = dataclasses.asdict(jax.tree.map(np.asarray, st.results))
    records = {} if st.records is None else dataclasses.asdict(jax.tree.map(np.asarray, st.records))
    trial_moves = int(np.asarray(results["moves"]).sum())
    slot_moves = iterations * base.slots
    stats = {"iterations": iterations, "slots": base.slots, "slot_moves": slot_moves, "trial_moves": trial_moves,
             "utilisation": trial_moves / max(1, slot_moves), "chunk_moves": base.chunk_moves, "chunk_s": chunk_s}
    return results, records, stats
