"""The one module that reaches into MJX's private code: differentiable tracing of ``mujoco-mjx`` 3.17.0.

MJX as shipped traces fine for simulation, but its derivatives break in three ways on the
project's physics (elliptic cone, Newton solver):

* **zero norms**: the line search takes ``sqrt(tsqr)`` of the tangential force of every elliptic contact,
  and ``sqrt(rows_0 * rows_2)`` for its tolerance; both are exactly 0 where a contact has no tangential
  force, and the derivative of ``sqrt`` at 0 is infinite (NaN tangents). ``_update_constraint``'s norm of
  the friction components goes through ``math.norm``, which is already zero-safe (it swaps a zero vector
  for ones), so it is left as is; :data:`RECORDED_DIGESTS` still pins its source.
* **reverse mode**: the Newton solver is a ``lax.while_loop``, which JAX cannot differentiate backwards.
* **no gradient before contact**: a separated pair has no constraint row, so nothing flows through it.

:func:`differentiable_solver` is a context manager: code *traced* inside it (``jax.jit(f).lower(...)``,
the first call of a jitted function, ``jax.jvp``) sees MJX with these changes; outside it MJX is untouched.
:func:`traced_with` wraps a function so that its body always traces inside the context. The changes are
built at runtime from MJX's own source by exact text edits (each must match the recorded number of
times), executed into a fresh module, and swapped in as module attributes for the duration of the
context; nothing in site-packages is written and importing this module changes nothing.

* ``sqrt`` at 0 returns 0 with a zero derivative (same value for every input, NaN for negative ones as
  before), so forward simulation is bit-for-bit MJX's (``tests/test_mjx_adapter.py``).
* ``fixed_iterations=True``: the solver's ``while_loop`` becomes MJX's own scan-based loop of
  ``opt.iterations`` trips that skips finished iterations (values equal the while loop's), so reverse mode
  works; ``checkpoint_steps=True`` also rematerialises each physics step in the backward pass.
* ``smoothing=ContactSmoothing(width_mm)``: contacts from distance in the derivatives only (as DiffMJX,
  Paulus et al. 2025): each physics step is taken twice from the same state, as MJX does it and with
  separated pairs closer than ``width_mm`` given a weak virtual contact (MJX's sphere-convex collider then
  reports their gap instead of its "no contact" 1.0); the step's value is the first, its derivative the
  second's (a straight-through estimator). The forward simulation is unchanged.

Every entry point checks the installed versions first (:func:`check_versions`) and refuses any other.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import importlib.metadata
import inspect
import types

import jax
import jax.numpy as jnp
import mujoco
from mujoco import mjx
from mujoco.mjx._src import collision_convex as _mjx_convex
from mujoco.mjx._src import collision_driver as _mjx_collision
from mujoco.mjx._src import constraint as _mjx_constraint
from mujoco.mjx._src import forward as _mjx_forward
from mujoco.mjx._src import math as _mjx_math
from mujoco.mjx._src import mesh as _mjx_mesh
from mujoco.mjx._src import solver as _mjx_solver
from mujoco.mjx._src.types import GeomType

#: The releases this module was written and tested against.
EXPECTED_VERSIONS = {"mujoco-mjx": "3.17.0", "mujoco": "3.17.0"}

#: sha256 of the source of every upstream function the edits touch or rely on, as in mujoco-mjx 3.17.0.
RECORDED_DIGESTS = {
    "solver._LSPoint.create": "dc57c3118f5a478cabe1719ba9f1f248af169f199ed3d03cb410e9f1427575bc",
    "solver._linesearch": "3552ac011bdd2685af5025b3716c7302df5ab53ff0a291f4f937074679907a8d",
    "solver._update_constraint": "fecda1b36c8f241c3c8f78f366a8d3187ed351ba5d8d7a3259d86eab8c23372b",
    "solver._while_loop_scan": "3a0c142a175150c7aa0b0a5a8dff85f4842202df2b9e1fe4655191dbcc808e17",
    "solver.solve": "15e8939f33c59a0e886cb17c346148d1a7886b14d465e8562c704ff247e95f76",
    "math.norm": "6a171ffe1e1357c951d32e0e2b5183548036e406f1b986e297748ea0fc934f31",
    "constraint._efc_contact_frictionless": "b372c4128d1f108e274d816c69a116ba135013e9974c38c3a2b9412b8a5ba71c",
    "constraint._efc_contact_pyramidal": "9ece4157a99650a99abe642f183e8ed9af16f5041dd40b055c9667eb15de6288",
    "constraint._efc_contact_elliptic": "6c86b5db7f615da34f442c04926953099c1650eb634be19f94e4d9c52faf323b",
    "constraint.make_constraint": "728d138138a7d6c9f3af29872899509ed3135911819f541c30e749425f8fa841",
    "collision_convex._sphere_convex": "f80e7a12224f88b88fdc8c3fc56d7f6062e3c86ec074510414ab2c6f3fb090f1",
    "collision_convex.sphere_convex": "6e2cf1b791303792a830468c0758d0c4043337e87211ac3bf9d7fce8ef9462de",
    "collision_driver.collision": "7575d7a2465e5510530111587ef5bf3a1a9f96cb593cfce53c3515e7c1255e42",
    "forward.forward": "e7c5ae1ffcbdfdcf5cd0c159e011df716a4051b328bce12f9a4c3bd08d9eddfd",
    "forward.fwd_position": "1c1e628b482b1204a1ff948c9c43692ace3be9411077ef6d2d175220cc6ec31a",
    "forward.step": "5b6ec3ee467d40ddd18a1af2a56e7fabbf21222e49d5af00bf9950d82b95ac36",
}

_MODULES = {
    "solver": _mjx_solver,
    "math": _mjx_math,
    "constraint": _mjx_constraint,
    "forward": _mjx_forward,
    "collision_convex": _mjx_convex,
    "collision_driver": _mjx_collision,
}
#: The collision functions (MJX's sphere-convex collider: sphere-box and sphere-mesh pairs, e.g. the TacTip and a
#: prism) that report a separated pair's distance to contacts from distance instead of MJX's "no contact" 1.0.
_SMOOTHED_PAIRS = ((GeomType.SPHERE, GeomType.BOX), (GeomType.SPHERE, GeomType.MESH))


class MJXVersionError(RuntimeError):
    """The installed MJX is not the release the adapter was written for."""


@dataclasses.dataclass(frozen=True)
class ContactSmoothing:
    """Contacts from distance in the backward pass: separated pairs within ``width_mm`` get a virtual contact.

    The virtual contact's reference pulls the pair apart as if it touched at ``width_mm``, with an impedance
    rising smoothly from 0 at ``width_mm`` to ``strength`` at zero distance (MuJoCo's ``solimp`` spline,
    ``dmax = strength``). Pairs in contact keep their own rows. Only derivatives see it. Pairs that MJX's
    sphere-convex collider handles (:data:`_SMOOTHED_PAIRS`) get virtual contacts; other separated pairs
    whose colliders report a distance do too.
    """

    width_mm: float
    strength: float = 0.01

    def __post_init__(self):
        if not self.width_mm > 0:
            raise ValueError(f"smoothing width_mm must be > 0, got {self.width_mm}")
        if not 0 < self.strength < 1:
            raise ValueError(f"smoothing strength must be in (0, 1), got {self.strength}")


@dataclasses.dataclass(frozen=True)
class _Edit:
    old: str
    new: str
    count: int


_SQRT_EDITS = (
    _Edit("      t = jp.sqrt(tsqr)  # tangential force\n", "      t = _mjx_push_sqrt(tsqr)  # tangential force\n", 1),
    _Edit(
        "  dmag = 2.0 * jp.sqrt(rows_0 * rows_2) + jp.abs(quad_gauss[1])\n",
        "  dmag = 2.0 * _mjx_push_sqrt(rows_0 * rows_2) + jp.abs(quad_gauss[1])\n",
        1,
    ),
)
_LOOP_EDITS = (
    _Edit(
        "    ctx = jax.lax.while_loop(cond, body, ctx)\n",
        "    ctx = _mjx_push_fixed_loop(cond, body, ctx, m.opt.iterations)\n",
        1,
    ),
)
_GAP_EDITS = (
    _Edit(
        "  dist = jp.where(has_separating_axis, 1.0, d - sphere.size[0])\n",
        "  dist = _mjx_push_gap(has_separating_axis, d - sphere.size[0])\n",
        1,
    ),
)
_ROW_ARGS = "        {aref} * active,\n        {imp},\n        invweight,\n        {ref},\n        {solimp},\n"
# every contact row function (frictionless, pyramidal, elliptic) takes its activity, reference distance,
# impedance distance and solimp from _mjx_push_cfd
_CFD_EDITS = (
    _Edit(
        "    pos = c.dist - c.includemargin\n    active = pos < 0\n",
        "    pos = c.dist - c.includemargin\n    active, pos, pos_imp, solimp_row = _mjx_push_cfd(pos, c.solimp)\n",
        3,
    ),
    _Edit(
        _ROW_ARGS.format(aref="pos", imp="pos", ref="c.solref", solimp="c.solimp"),
        _ROW_ARGS.format(aref="pos", imp="pos_imp", ref="c.solref", solimp="solimp_row"),
        2,
    ),
    _Edit(
        _ROW_ARGS.format(aref="pos_aref", imp="pos", ref="solref", solimp="c.solimp"),
        _ROW_ARGS.format(aref="pos_aref", imp="pos_imp", ref="solref", solimp="solimp_row"),
        1,
    ),
)


def installed_versions() -> dict:
    return {name: importlib.metadata.version(name) for name in EXPECTED_VERSIONS}


def check_versions() -> None:
    """Raise :class:`MJXVersionError` naming the installed and expected versions unless they match exactly."""
    got = installed_versions()
    bad = {k: v for k, v in got.items() if v != EXPECTED_VERSIONS[k]}
    if bad:
        desc = ", ".join(f"{k} {v} is installed, {EXPECTED_VERSIONS[k]} expected" for k, v in bad.items())
        raise MJXVersionError(
            f"mjx_adapter: {desc}; its edits of MJX's private solver were written for "
            f"mujoco-mjx {EXPECTED_VERSIONS['mujoco-mjx']} only (pin it, or re-derive the edits)"
        )


def supported() -> bool:
    """Whether the installed MJX is the one the edits were written for (versions and sources)."""
    try:
        check_versions()
        _check_digests()
    except MJXVersionError:
        return False
    return True


def _object(qualname: str):
    mod, *path = qualname.split(".")
    obj = _MODULES[mod]
    for p in path:
        obj = getattr(obj, p)
    return obj


def upstream_digests() -> dict:
    """sha256 of the installed source of each function in :data:`RECORDED_DIGESTS`."""
    return {k: hashlib.sha256(inspect.getsource(_object(k)).encode()).hexdigest() for k in RECORDED_DIGESTS}


def safe_sqrt(x):
    """``sqrt(x)`` with the same value for every ``x`` (NaN below 0) and a zero derivative at ``x == 0``."""
    zero = x == 0
    return jnp.where(zero, x * 0, jnp.sqrt(jnp.where(zero, jnp.ones_like(x), x)))


def fixed_trip_loop(cond, body, init, trips: int):
    """``lax.while_loop(cond, body, init)`` for loops that stop within ``trips``: a scan of ``trips`` iterations,
    each keeping its input where ``cond`` is false (what a batched while loop does), so reverse mode works."""

    def one(x, _):
        go = cond(x)
        return jax.tree.map(lambda new, old: jnp.where(go, new, old), body(x), x), None

    return jax.lax.scan(one, init, None, length=trips)[0]


def _cfd_rows(s: ContactSmoothing | None):
    """The contact rows' activity, reference distance, impedance distance and ``solimp`` (with or without CFD)."""
    if s is None:
        return lambda pos, solimp: (pos < 0, pos, pos, solimp)
    w = s.width_mm / 1000.0

    def rows(pos, solimp):
        virtual = (pos >= 0) & (pos < w)
        virt_imp = jnp.asarray([mujoco.mjMINIMP, s.strength, w, 0.5, 2.0], solimp.dtype)
        return (
            (pos < 0) | virtual,
            jnp.where(virtual, pos - w, pos),
            jnp.where(virtual, w - pos, pos),
            jnp.where(virtual, virt_imp, solimp),
        )

    return rows


def _gap(s: ContactSmoothing):
    """The sphere-convex collider's distance: MJX's 1.0 ("no contact") for separated pairs, but the gap itself for
    those within the smoothing width."""
    w = s.width_mm / 1000.0
    return lambda separated, gap: jnp.where(separated & (gap >= w), jnp.ones_like(gap), gap)


def _patched(module, edits, extra: dict) -> types.ModuleType:
    """A fresh module from ``module``'s source with ``edits`` applied (each matched exactly ``count`` times)."""
    src = inspect.getsource(module)
    for e in edits:
        n = src.count(e.old)
        if n != e.count:
            raise MJXVersionError(
                f"mjx_adapter: {module.__name__} has {n} copies of the code an edit replaces "
                f"({e.count} expected): {e.old.strip()[:60]!r}"
            )
        src = src.replace(e.old, e.new)
    mod = types.ModuleType(f"mjx_push_patched_{module.__name__.rsplit('.', 1)[-1]}")
    # the upstream name, so that dataclasses (which look classes' modules up in sys.modules) find one
    mod.__dict__.update(extra, __name__=module.__name__)
    # dont_inherit: this file's `from __future__ import annotations` would turn MJX's field types into strings
    exec(compile(src, f"<mjx_adapter: {module.__name__}>", "exec", dont_inherit=True), mod.__dict__)  # noqa: S102
    return mod


def _check_digests() -> None:
    got = upstream_digests()
    bad = sorted(k for k, v in got.items() if v != RECORDED_DIGESTS[k])
    if bad:
        raise MJXVersionError(
            f"mjx_adapter: MJX's source differs from {EXPECTED_VERSIONS['mujoco-mjx']}'s in "
            f"{', '.join(bad)}; the edits are not safe on it"
        )


@functools.cache
def _solver(fixed_iterations: bool) -> types.ModuleType:
    edits = _SQRT_EDITS + (_LOOP_EDITS if fixed_iterations else ())
    return _patched(_mjx_solver, edits, {"_mjx_push_sqrt": safe_sqrt, "_mjx_push_fixed_loop": fixed_trip_loop})


@functools.cache
def _constraint(smoothing: ContactSmoothing | None) -> types.ModuleType:
    return _patched(_mjx_constraint, _CFD_EDITS, {"_mjx_push_cfd": _cfd_rows(smoothing)})


@functools.cache
def _convex(smoothing: ContactSmoothing) -> types.ModuleType:
    return _patched(_mjx_convex, _GAP_EDITS, {"_mjx_push_gap": _gap(smoothing)})


@contextlib.contextmanager
def _swapped(obj, name: str, value):
    old = getattr(obj, name)
    setattr(obj, name, value)
    try:
        yield
    finally:
        setattr(obj, name, old)


@contextlib.contextmanager
def _swapped_item(mapping: dict, key, value):
    old = mapping[key]
    mapping[key] = value
    try:
        yield
    finally:
        mapping[key] = old


@jax.custom_jvp
def _straight_through(hard, soft):
    """``hard``'s value with ``soft``'s derivative."""
    del soft
    return hard


@_straight_through.defjvp
def _straight_through_jvp(primals, tangents):
    return primals[0], tangents[1]


def _smoothed_step(smoothing: ContactSmoothing, plain_step):
    """A physics step whose value is ``plain_step``'s and whose derivative is the contacts-from-distance step's."""
    soft_constraint = _constraint(smoothing).make_constraint
    soft_collider = _convex(smoothing).sphere_convex

    def step(m, d):
        hard = plain_step(m, jax.lax.stop_gradient(d))
        with contextlib.ExitStack() as stack:
            stack.enter_context(_swapped(_mjx_constraint, "make_constraint", soft_constraint))
            for key in _SMOOTHED_PAIRS:
                stack.enter_context(_swapped_item(_mjx_collision._COLLISION_FUNC, key, soft_collider))
            soft = plain_step(m, d)
        pick = lambda h, s: _straight_through(h, s) if jnp.issubdtype(h.dtype, jnp.inexact) else h  # noqa: E731
        return jax.tree.map(pick, hard, soft)

    return step


@contextlib.contextmanager
def differentiable_solver(
    fixed_iterations: bool = False, checkpoint_steps: bool = False, smoothing: ContactSmoothing | None = None
):
    """Trace MJX with zero-safe square roots (and, on request, a fixed-trip solver loop and contact smoothing).

    Only tracing inside the ``with`` block is affected; a function jitted and traced before it keeps its
    compiled MJX. Not thread-safe (it swaps module attributes while open).
    """
    check_versions()
    _check_digests()
    with contextlib.ExitStack() as stack:
        stack.enter_context(_swapped(_mjx_solver, "solve", _solver(fixed_iterations).solve))
        step = _mjx_forward.step
        if smoothing is not None:
            step = _smoothed_step(smoothing, step)
        if checkpoint_steps:
            step = jax.checkpoint(step)
        if step is not _mjx_forward.step:
            stack.enter_context(_swapped(mjx, "step", step))
        yield


def traced_with(fn, **options):
    """``fn`` whose body always traces inside ``differentiable_solver(**options)`` (wrap before ``jax.jit``)."""

    @functools.wraps(fn)
    def wrapped(*args, **kwargs):
        with differentiable_solver(**options):
            return fn(*args, **kwargs)

    return wrapped


# --- private model and data fields ------------------------------------------------------------------------


def mesh_convex(model) -> tuple:
    """The convex hulls MJX's sphere-mesh collider reads (``mjx.Model``'s private ``_impl.mesh_convex``)."""
    check_versions()
    return tuple(model._impl.mesh_convex)


def with_mesh_hulls(model, faces, face_normals):
    """``model`` with mesh ``k``'s hull faces and face normals replaced by ``faces[k]`` / ``face_normals[k]``
    (same shapes as MJX's own: a union scene's mesh slots take each trial's hulls this way)."""
    check_versions()
    convex = list(model._impl.mesh_convex)
    for k in range(len(faces)):
        convex[k] = convex[k].replace(face=faces[k], face_normal=face_normals[k])
    return model.replace(_impl=model._impl.replace(mesh_convex=tuple(convex)))


def mesh_hull(mj_model, mesh_id: int):
    """``(faces (F, P, 3), face normals (F, 3))`` of the convex hull ``mjx.put_model`` builds for a mesh."""
    check_versions()
    c = _mjx_mesh.convex(mj_model, int(mesh_id))
    return c.face, c.face_normal


def contacts(data):
    """The contacts of an ``mjx.Data`` (``geom`` pairs, ``dist``...): MJX keeps them in its private ``_impl``."""
    check_versions()
    return data._impl.contact


def backends_started() -> bool:
    """Whether JAX has created its backends (after which XLA flags no longer take effect)."""
    from jax._src import xla_bridge  # noqa: PLC0415 - JAX's private module, read here only

    return bool(xla_bridge.backends_are_initialized())
