"""Which engine runs a set of trials: MJX (``mjx``: batched, differentiable, float32) or C MuJoCo (``mujoco``:
one trial a core, float64), and ``auto``'s choice between them by a measured cost model.

``auto`` estimates each backend's wall time for the trials (:func:`estimates`) and takes the cheaper, except
where only MJX serves: gradients (traced params), or a layout asked for (batches and pools are MJX's). The
model's constants (:data:`COSTS`) were measured with ``benchmarks/backend_cost.py``; the figures and the
commands are in ``benchmarks/RESULTS.md``. A trial's cost is proportional to its physics steps; both backends
are charged the same expected moves a trial (:data:`EXPECTED_MOVES`, an Experiment 1 trial's mean).
"""

from __future__ import annotations

import dataclasses
import math

import jax

from mjx_push import validation
from mjx_push.engine import cbackend
from mjx_push.engine.layout import ACCELERATOR_WIDTH
from mjx_push.engine.options import RunOptions

#: Moves a trial is expected to take (an Experiment 1 trial reaches its target in about this many).
EXPECTED_MOVES = 130
#: The physics steps of a move the costs below were measured at (the default config at 5 ms).
STEPS_PER_MOVE = 52
#: The most seconds of CNN frames the ``mujoco`` backend takes on; beyond, the host cannot serve in reason.
CNN_HOST_LIMIT_S = 3600.0


@dataclasses.dataclass(frozen=True)
class Costs:
    """Measured seconds (one move = :data:`STEPS_PER_MOVE` physics steps)."""

    c_move_core_s: float  # one trial's move in C MuJoCo with the NumPy controller, on one core
    c_start_s: float  # starting the worker processes
    c_cnn_frame_core_s: float  # one CNN frame (render + preprocess + network) on one core, JAX CPU
    mjx_cpu_start_s: float  # an MJX program's compile on the CPU (persistent cache warm)
    mjx_cpu_move_core_s: float  # one trial's move in an MJX pool on the CPU, per core
    mjx_cpu_cnn_frame_core_s: float  # one batched CNN frame in MJX on the CPU, per core
    mjx_acc_start_s: float  # an MJX program's start on an accelerator (the program store warm)
    mjx_acc_iteration_s: float  # one pool iteration (one move of up to ACCELERATOR_WIDTH trials)
    mjx_acc_cnn_iteration_s: float  # the CNN's share of an iteration, per 512 trials side by side


#: This repository's measurements (``benchmarks/RESULTS.md``, *Two engines*): the C MuJoCo and MJX CPU fields
#: from the 2-core CPU; the accelerator's oracle fields from a GPU host (the program store warm); the CNN
#: fields are estimates until measured.
COSTS = Costs(
    c_move_core_s=1.9e-3,
    c_start_s=2.0,
    c_cnn_frame_core_s=0.05,
    mjx_cpu_start_s=54.0,
    mjx_cpu_move_core_s=6.6e-3,
    mjx_cpu_cnn_frame_core_s=0.05,
    mjx_acc_start_s=2.5,
    mjx_acc_iteration_s=0.13,
    mjx_acc_cnn_iteration_s=0.1,
)


@dataclasses.dataclass(frozen=True)
class Choice:
    """The backend a run takes, why, and the estimates (s) it was chosen on (empty where not estimated)."""

    backend: str
    reason: str
    estimates: dict = dataclasses.field(default_factory=dict)


def steps_per_move(cfg) -> int:
    return cfg.move_substeps + cfg.tap_substeps + cfg.settle_substeps + cfg.back_substeps


def estimates(n: int, cfg, perception: str, device: str, cores: int, costs: Costs = COSTS) -> dict:
    """Estimated wall seconds of ``n`` trials in each backend: ``{"mujoco": s, "mjx": s}``; ``device``: JAX's
    default backend (``cpu``, ``gpu``, ``tpu``), ``cores``: the host's cores."""
    moves = min(cfg.max_moves, EXPECTED_MOVES) * steps_per_move(cfg) / STEPS_PER_MOVE
    frames = n * min(cfg.max_moves, EXPECTED_MOVES)
    cnn = perception == "cnn"
    c_core = n * moves * costs.c_move_core_s + (frames * costs.c_cnn_frame_core_s if cnn else 0.0)
    c = costs.c_start_s + c_core / max(1, min(n, cores))
    if device == "cpu":
        m_core = n * moves * costs.mjx_cpu_move_core_s + (frames * costs.mjx_cpu_cnn_frame_core_s if cnn else 0.0)
        m = costs.mjx_cpu_start_s + m_core / max(1, cores)
    else:
        width = min(n, ACCELERATOR_WIDTH)
        per_iter = costs.mjx_acc_iteration_s + (costs.mjx_acc_cnn_iteration_s * width / 512 if cnn else 0.0)
        m = costs.mjx_acc_start_s + moves * math.ceil(n / width) * per_iter
    return {"mujoco": round(c, 2), "mjx": round(m, 2)}


def traced(params) -> bool:
    """Whether ``params`` are being differentiated or traced (a JAX transform is running the engine)."""
    return any(isinstance(x, jax.core.Tracer) for x in jax.tree.leaves(params))


def check_mujoco(n: int, cfg, options: RunOptions, params, cores: int) -> None:
    """Refuse, naming the feature and the backend that has it, what the ``mujoco`` backend cannot do."""
    if traced(params):
        raise validation.InputError(
            "backend mujoco: gradients (traced trial params) need the mjx backend; "
            "C MuJoCo cannot differentiate a trial (use backend mjx)"
        )
    if options.perception == "cnn":
        frames_s = n * cfg.max_moves * COSTS.c_cnn_frame_core_s / max(1, min(n, cores))
        if frames_s > CNN_HOST_LIMIT_S:
            raise validation.InputError(
                f"backend mujoco: perception cnn for {n} trials x {cfg.max_moves} moves is up to "
                f"{frames_s / 3600:.1f} h of CNN frames on this host's {cores} cores (the limit is "
                f"{CNN_HOST_LIMIT_S / 3600:g} h); the mjx backend batches the CNN on an accelerator (use backend mjx)"
            )


def choose(n: int, cfg, options: RunOptions, params, device: str | None = None, cores: int | None = None) -> Choice:
    """The backend for ``n`` trials with ``options`` (``options.backend``, or ``auto``'s choice)."""
    device = jax.default_backend() if device is None else device
    cores = cbackend.host_cores() if cores is None else cores
    if options.backend == "mujoco":
        check_mujoco(n, cfg, options, params, cores)
        return Choice("mujoco", "asked for")
    if options.backend == "mjx":
        return Choice("mjx", "asked for")
    if traced(params):
        return Choice("mjx", "auto: gradients need MJX")
    if options.layout != "auto" or options.chunk is not None or options.slots is not None:
        return Choice("mjx", "auto: a batch or pool layout was asked for (MJX's)")
    est = estimates(n, cfg, options.perception, device, cores)
    pick = min(est, key=est.get)
    if pick == "mujoco" and options.perception == "cnn":
        try:
            check_mujoco(n, cfg, options, params, cores)
        except validation.InputError:
            pick = "mjx"
    how = f"{n} {options.perception} trials on {device} with {cores} host cores"
    return Choice(pick, f"auto: {how}, estimated mujoco {est['mujoco']:.1f} s, mjx {est['mjx']:.1f} s", est)
