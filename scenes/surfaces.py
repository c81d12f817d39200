"""Supporting surfaces: the polyethylene foam sheet laid flat or bent over a former.

Paper (Section III.E, IV.B): a medium-density closed-cell polyethylene foam
sheet, laid flat (planar) or bent over a hardboard former (convex, concave);
the convex surface rises 45 mm at the centre of the work area, the concave one
is 45 mm higher at the edges than at the centre. Everything else is assumed:

* the bend is a circular (cylinder-like) arc along the work z axis (the
  start-to-target direction) and constant along work y;
* the arc is centred on the work-area centre ``(y, z) = (100, 200)`` mm (the
  starts and the target span y in [0, 200], z in [0, 400]) and spans
  ``half_span_mm = 350`` mm either side of it (a 700 mm sheet); beyond the
  former the height holds its edge value (convex: the flat table level;
  concave: the rim, 45 mm up). The length is calibrated, not given: it is
  where Table 1's gains give the real robot's curved results in simulation
  (``benchmarks/sheet_calibration.py``; ``benchmarks/results/HISTORY.md``, *The bent
  sheet's length, calibrated*). An earlier, assumed length was 600 mm;
  ``SurfaceSpec(kind, half_span_mm=300)`` is that surface;
* the planar surface lies at work ``x = SURFACE_LEVEL_W_MM = -25`` mm, so the
  20 mm tip centred at the work origin clears it by 5 mm;
* foam contact: soft (a resting object sinks ~0.5-1 mm).

All three surfaces are ONE MuJoCo heightfield of fixed size and resolution, so
a compiled MJX model switches surface by replacing ``mjx.Model.hfield_data``
with :func:`hfield_data` (elevation / :data:`HFIELD_ELEVATION_RANGE_MM`,
in [0, 1]; planar = zeros) without recompiling.

Heightfield layout (MuJoCo): the hfield geom sits in the world (= robot base
B) frame unrotated, so its local x is B x = work +z and its local y is B y =
work -y. ``model.hfield_data`` is row-major, ``nrow x ncol``; row ``r`` lies
at local ``y = -size[1] + r * 2 size[1] / (nrow - 1)`` and column ``c`` at
local ``x = -size[0] + c * 2 size[0] / (ncol - 1)``. Hence row 0 is the work
``y = HFIELD_Y_RANGE_W_MM[1]`` edge and column 0 the work ``z =
HFIELD_Z_RANGE_W_MM[0]`` edge. (An MJCF ``elevation=`` attribute lists the
rows in the opposite order, top row first, and MuJoCo rescales it to [0, 1];
:mod:`builder` handles both.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjx_push import frames

SURFACE_KINDS = ("planar", "convex", "concave")

#: Planar surface level along work x (up), mm: assumed (tip centre at the work
#: origin is 25 mm above the foam, the tip's lowest point 5 mm above it).
SURFACE_LEVEL_W_MM = -25.0
#: Work-area centre (work y, z), mm: assumed, the middle of the starts/target box.
WORK_AREA_CENTRE_YZ_MM = (100.0, 200.0)
#: Paper: convex rises / concave edges rise 45 mm.
PAPER_SAGITTA_MM = 45.0
#: Half-length of the bent sheet along work z, mm: calibrated (a 700 mm sheet: Table 1's gains give the paper's
#: convex and concave means there, ``benchmarks/sheet_calibration.py``); an assumed 600 mm sheet before the calibration.
DEFAULT_HALF_SPAN_MM = 350.0

#: Heightfield coverage in work coordinates (mm): 800 x 800 mm around the work area.
HFIELD_Y_RANGE_W_MM = (-300.0, 500.0)
HFIELD_Z_RANGE_W_MM = (-200.0, 600.0)
#: Elevation scale (hfield ``size[2]``): data 1.0 = 45 mm above the planar level.
HFIELD_ELEVATION_RANGE_MM = PAPER_SAGITTA_MM
#: Heightfield base thickness below the planar level (hfield ``size[3]``), mm.
HFIELD_BASE_MM = 20.0
#: Grid: columns along work z (the curved direction), 12.5 mm apart (chord
#: error < 0.02 mm on the 1022 mm radius arc); rows along work y, where all
#: surfaces are constant, so a coarse 400 mm pitch suffices and keeps MJX's
#: per-step hfield sub-grid (and cost) small.
HFIELD_NCOL = 65
HFIELD_NROW = 3

#: Foam contact (object-surface pairs), assumed: closed-cell PE foam is soft;
#: solref (timeconst s, dampratio) and solimp chosen so that a resting prism
#: sinks ~0.5-1 mm (measured: see scenes/README.md).
FOAM_SOLREF = (0.065, 1.0)
FOAM_SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)


@dataclass(frozen=True)
class SurfaceSpec:
    """One of the paper's three foam surfaces.

    ``sagitta_mm`` is the convex rise at the centre or the concave rise at the
    edges (paper: 45 mm); it must not exceed :data:`HFIELD_ELEVATION_RANGE_MM`.
    ``half_span_mm`` is the assumed half-length of the bent sheet along work z.
    """

    kind: str = "planar"
    sagitta_mm: float = PAPER_SAGITTA_MM
    half_span_mm: float = DEFAULT_HALF_SPAN_MM
    solref: tuple[float, float] = FOAM_SOLREF
    solimp: tuple[float, float, float, float, float] = FOAM_SOLIMP

    def __post_init__(self):
        if self.kind not in SURFACE_KINDS:
            raise ValueError(f"SurfaceSpec.kind: must be one of {SURFACE_KINDS}, got {self.kind!r}")
        if not (0 < self.sagitta_mm <= HFIELD_ELEVATION_RANGE_MM):
            raise ValueError(
                f"SurfaceSpec.sagitta_mm: must be in (0, {HFIELD_ELEVATION_RANGE_MM}] (hfield elevation range), "
                f"got {self.sagitta_mm!r}"
            )
        if not (self.half_span_mm > self.sagitta_mm):
            raise ValueError(f"SurfaceSpec.half_span_mm: must exceed sagitta_mm, got {self.half_span_mm!r}")
        if len(self.solref) != 2 or len(self.solimp) != 5:
            raise ValueError("SurfaceSpec.solref/solimp: need 2 and 5 values (MuJoCo solref, solimp)")
        object.__setattr__(self, "solref", tuple(float(x) for x in self.solref))
        object.__setattr__(self, "solimp", tuple(float(x) for x in self.solimp))

    @property
    def radius_mm(self) -> float:
        """Radius of the circular arc with this sagitta over ``2 half_span_mm``."""
        return (self.half_span_mm**2 + self.sagitta_mm**2) / (2.0 * self.sagitta_mm)


def surface_spec(surface) -> SurfaceSpec:
    """A :class:`SurfaceSpec` from a spec or a kind name (``'planar'``, ``'convex'``, ``'concave'``)."""
    if isinstance(surface, SurfaceSpec):
        return surface
    if isinstance(surface, str):
        return SurfaceSpec(kind=surface)
    raise ValueError(f"surface: must be a SurfaceSpec or one of {SURFACE_KINDS}, got {surface!r}")


BUILTIN_SURFACES: dict[str, SurfaceSpec] = {k: SurfaceSpec(kind=k) for k in SURFACE_KINDS}

#: Steepest end of a bent sheet :func:`bent_surfaces` accepts (deg).
MAX_SHEET_END_SLOPE_DEG = 45.0
#: Heightfield column pitch along work z (mm).
HFIELD_Z_PITCH_MM = (HFIELD_Z_RANGE_W_MM[1] - HFIELD_Z_RANGE_W_MM[0]) / (HFIELD_NCOL - 1)
#: Length (mm) of the bent foam sheet by default: the calibrated ``2 * DEFAULT_HALF_SPAN_MM``.
DEFAULT_SHEET_LENGTH_MM = 2.0 * DEFAULT_HALF_SPAN_MM


def bent_surfaces(
    sheet_length_mm: float = DEFAULT_SHEET_LENGTH_MM, rise_mm: float = PAPER_SAGITTA_MM
) -> dict[str, SurfaceSpec]:
    """``{kind: SurfaceSpec}`` for the three surfaces with a foam sheet of this length (mm, along work z) bent
    to this rise (mm): a user's own former. The defaults give :data:`BUILTIN_SURFACES`; the planar surface
    ignores both. Raises ``ValueError`` naming ``sheet_length_mm`` or ``rise_mm`` when out of range."""
    if not (0 < rise_mm <= HFIELD_ELEVATION_RANGE_MM):
        raise ValueError(
            f"rise_mm: must be in (0, {HFIELD_ELEVATION_RANGE_MM:g}] mm (the heightfield's elevation "
            f"range), got {rise_mm!r}"
        )
    if not (sheet_length_mm > 2 * rise_mm):
        raise ValueError(
            f"sheet_length_mm: must exceed twice rise_mm ({2 * rise_mm:g} mm) for a circular arc, "
            f"got {sheet_length_mm!r}"
        )
    out = {
        k: SurfaceSpec(kind=k, sagitta_mm=float(rise_mm), half_span_mm=float(sheet_length_mm) / 2.0)
        for k in SURFACE_KINDS
    }
    end_slope = float(np.abs(slope_deg(out["convex"], WORK_AREA_CENTRE_YZ_MM[1] + out["convex"].half_span_mm - 1e-6)))
    if end_slope > MAX_SHEET_END_SLOPE_DEG:
        shortest = 2 * rise_mm * (1 + np.sqrt(2))
        raise ValueError(
            f"sheet_length_mm: a {sheet_length_mm:g} mm sheet rising {rise_mm:g} mm ends {end_slope:.1f} deg "
            f"steep; the tip-follows-the-surface model and the heightfield's {HFIELD_Z_PITCH_MM:g} mm pitch "
            f"hold to {MAX_SHEET_END_SLOPE_DEG:g} deg (a sheet of at least {shortest:.0f} mm at this rise)"
        )
    return out


def resolve(surface, surfaces: dict[str, SurfaceSpec] | None = None) -> SurfaceSpec:
    """The :class:`SurfaceSpec` a trial's ``surface`` (a spec or a kind name) stands for; a kind name is looked up
    in ``surfaces`` (e.g. :func:`bent_surfaces`' mapping) when given, else it is the built-in surface."""
    if surfaces is not None and isinstance(surface, str) and surface in surfaces:
        return surfaces[surface]
    return surface_spec(surface)


def _arc_rise(xp, surface: SurfaceSpec, z_w):
    """Convex arc rise above its chord ends, 0 beyond the span (works for numpy and jax.numpy)."""
    d = z_w - WORK_AREA_CENTRE_YZ_MM[1]
    L, s = surface.half_span_mm, surface.sagitta_mm
    R = surface.radius_mm
    dc = xp.clip(d, -L, L)
    return xp.sqrt(R * R - dc * dc) - (R - s)


def _height(xp, surface: SurfaceSpec, y_w, z_w):
    y_w, z_w = xp.broadcast_arrays(y_w, z_w)
    if surface.kind == "planar":
        return xp.zeros_like(z_w)
    rise = _arc_rise(xp, surface, z_w)
    return rise if surface.kind == "convex" else surface.sagitta_mm - rise


def height_mm(surface, y_w, z_w) -> np.ndarray:
    """Height (mm) of the surface above the planar level at work ``(y_w, z_w)`` (NumPy, exact arc)."""
    return _height(np, surface_spec(surface), np.asarray(y_w, dtype=np.float64), np.asarray(z_w, dtype=np.float64))


def height_mm_jnp(surface, y_w, z_w):
    """:func:`height_mm` in ``jax.numpy`` (jit/vmap/grad friendly; ``surface`` is static)."""
    import jax.numpy as jnp  # noqa: PLC0415 - NumPy set-up and C MuJoCo workers import surfaces without JAX

    z_w = jnp.asarray(z_w)
    if not jnp.issubdtype(z_w.dtype, jnp.floating):
        z_w = z_w.astype(jnp.float32)
    return _height(jnp, surface_spec(surface), jnp.asarray(y_w, dtype=z_w.dtype), z_w)


def _slope(xp, surface: SurfaceSpec, z_w):
    """d(height)/d(z_w) of the exact arc (0 on the flat parts)."""
    z_w = xp.asarray(z_w)
    if surface.kind == "planar":
        return xp.zeros_like(z_w)
    d = z_w - WORK_AREA_CENTRE_YZ_MM[1]
    L, R = surface.half_span_mm, surface.radius_mm
    inside = xp.abs(d) < L
    dc = xp.clip(d, -L, L)
    g = xp.where(inside, -dc / xp.sqrt(R * R - dc * dc), 0.0)
    return g if surface.kind == "convex" else -g


def slope_deg(surface, z_w) -> np.ndarray:
    """Slope (deg, signed as d(height)/d(z_w)) of the exact arc at work ``z_w`` (0 on the flat parts; NumPy)."""
    return np.degrees(np.arctan(_slope(np, surface_spec(surface), np.asarray(z_w, dtype=np.float64))))


def _clearance(xp, surface: SurfaceSpec, x_w, y_w, z_w, radius_mm):
    h = _height(xp, surface, y_w, z_w)
    cos_t = 1.0 / xp.sqrt(1.0 + _slope(xp, surface, z_w) ** 2)
    return (xp.asarray(x_w) - SURFACE_LEVEL_W_MM - h) * cos_t - radius_mm


def tip_clearance_mm(surface, x_w, y_w, z_w, radius_mm: float = 20.0):
    """Gap (mm, negative = penetrating) between a sphere at work ``(x_w, y_w, z_w)`` and the foam (NumPy).

    Uses the local tangent plane (exact on the planar surface, within ~0.1 mm
    on the 1 m radius arcs). Scenes carry no tip-foam contact by default, so
    trial code checks for the tip touching the foam with this instead.
    """
    s = surface_spec(surface)
    return _clearance(
        np, s, np.asarray(x_w, np.float64), np.asarray(y_w, np.float64), np.asarray(z_w, np.float64), radius_mm
    )


def tip_clearance_mm_jnp(surface, x_w, y_w, z_w, radius_mm: float = 20.0):
    """:func:`tip_clearance_mm` in ``jax.numpy`` (``surface`` is static)."""
    import jax.numpy as jnp  # noqa: PLC0415 - NumPy set-up and C MuJoCo workers import surfaces without JAX

    z_w = jnp.asarray(z_w)
    if not jnp.issubdtype(z_w.dtype, jnp.floating):
        z_w = z_w.astype(jnp.float32)
    return _clearance(
        jnp, surface_spec(surface), jnp.asarray(x_w, z_w.dtype), jnp.asarray(y_w, z_w.dtype), z_w, radius_mm
    )


def surface_x_w_mm(surface, y_w, z_w):
    """Work-frame x (up) of the foam top at work ``(y_w, z_w)``: ``SURFACE_LEVEL_W_MM + height``."""
    return SURFACE_LEVEL_W_MM + height_mm(surface, y_w, z_w)


# --- heightfield ---------------------------------------------------------------


@dataclass(frozen=True)
class SurfaceExtent:
    """Where the heightfield (the foam) is: work-frame ranges and MuJoCo geometry."""

    y_range_w_mm: tuple[float, float]
    z_range_w_mm: tuple[float, float]
    level_w_mm: float  # work x of the planar level
    elevation_range_mm: float
    base_mm: float
    nrow: int
    ncol: int
    geom_pos_b_m: tuple[float, float, float]  # hfield geom position in the world (base) frame
    size_m: tuple[float, float, float, float]  # MuJoCo hfield size (radius_x, radius_y, elevation_z, base_z)

    def contains(self, y_w, z_w, margin_mm: float = 0.0):
        """True where work ``(y_w, z_w)`` is on the foam at least ``margin_mm`` from its edge."""
        y_w, z_w = np.asarray(y_w), np.asarray(z_w)
        return (
            (y_w >= self.y_range_w_mm[0] + margin_mm)
            & (y_w <= self.y_range_w_mm[1] - margin_mm)
            & (z_w >= self.z_range_w_mm[0] + margin_mm)
            & (z_w <= self.z_range_w_mm[1] - margin_mm)
        )


def surface_extent() -> SurfaceExtent:
    """The heightfield's extent (the same for every surface)."""
    y0, y1 = HFIELD_Y_RANGE_W_MM
    z0, z1 = HFIELD_Z_RANGE_W_MM
    centre_w = np.array([SURFACE_LEVEL_W_MM, (y0 + y1) / 2, (z0 + z1) / 2])
    centre_b = frames.work_point_to_base_np(centre_w)
    return SurfaceExtent(
        y_range_w_mm=(y0, y1),
        z_range_w_mm=(z0, z1),
        level_w_mm=SURFACE_LEVEL_W_MM,
        elevation_range_mm=HFIELD_ELEVATION_RANGE_MM,
        base_mm=HFIELD_BASE_MM,
        nrow=HFIELD_NROW,
        ncol=HFIELD_NCOL,
        geom_pos_b_m=tuple(float(v) / 1000.0 for v in centre_b),
        # local x = base x = work z; local y = base y = work -y
        size_m=((z1 - z0) / 2000.0, (y1 - y0) / 2000.0, HFIELD_ELEVATION_RANGE_MM / 1000.0, HFIELD_BASE_MM / 1000.0),
    )


def hfield_grid_w_mm(extent: SurfaceExtent | None = None):
    """Work ``(y_w, z_w)`` of every hfield node, each ``(nrow, ncol)``, in MuJoCo's row order."""
    e = extent or surface_extent()
    # row r at local y = -ry + r*dy  ->  work y = y_max - r*dy (local y = -work y).
    y_rows = np.linspace(e.y_range_w_mm[1], e.y_range_w_mm[0], e.nrow)
    z_cols = np.linspace(e.z_range_w_mm[0], e.z_range_w_mm[1], e.ncol)
    return np.meshgrid(y_rows, z_cols, indexing="ij")


def hfield_data(surface) -> np.ndarray:
    """``model.hfield_data`` for ``surface``: ``(nrow * ncol,)`` float32 elevation in [0, 1], row-major."""
    y, z = hfield_grid_w_mm()
    h = height_mm(surface, y, z) / HFIELD_ELEVATION_RANGE_MM
    return np.clip(h, 0.0, 1.0).astype(np.float32).reshape(-1)


def max_hfield_chord_error_mm(surface) -> float:
    """Largest gap between the exact arc and the hfield's piecewise-linear profile, mm (sampled)."""
    s = surface_spec(surface)
    z = np.linspace(*HFIELD_Z_RANGE_W_MM, 20 * (HFIELD_NCOL - 1) + 1)
    nodes_z = np.linspace(*HFIELD_Z_RANGE_W_MM, HFIELD_NCOL)
    lin = np.interp(z, nodes_z, height_mm(s, 0.0, nodes_z))
    return float(np.max(np.abs(lin - height_mm(s, 0.0, z))))
