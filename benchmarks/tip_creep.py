"""Where the target-alignment moves go: lateral slip of the tip on the pushed face, phase by phase.

The alignment loop moves the sensor ``v`` mm along the pushed face each move
(``align`` in ``control.step``). If the face then slides back under the tip,
that move is lost. This script plays one Experiment 1 trial (blue square,
offset 0, angle 0, no randomisation) in C MuJoCo with the NumPy controller
(``np_push.CTrial``, the MJX trial's move) and, for moves ``--from``..``--to``,
records the tip centre's lateral coordinate in the object's frame after each
phase of the move (move to the command, tap forward, settle, back off). It
reports per move: the commanded lateral move, the lateral change from the
move phase, the change during contact (tap + settle + back), the part of that
explained by rolling of the face on the 20 mm sphere (R x yaw change), and
the remainder: creep of the soft contact.

    python benchmarks/tip_creep.py --cone pyramidal
    python benchmarks/tip_creep.py --cone elliptic --tip-solreffriction 0.01 1

``--cone`` builds the scene with ``Physics(cone=...)`` (default: ``Physics()``'s);
``--tip-solreffriction`` and ``--tip-solimp`` edit the C model only (MuJoCo uses
``solreffriction`` for elliptic cones; under the pyramidal cone friction shares
the normal's softness). Writes JSON with ``--out``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path

import _common as C
import jax
import np_push
import numpy as np

from mjx_push import control, experiments, frames, randomize
from mjx_push.physics import Physics
from mjx_push.placement import Placement
from mjx_push.scenario import Randomization

PHASES = ("move", "tap", "settle", "back")


def _lateral_in_object(tr, T_BS_mm) -> tuple[float, float]:
    """(tip-centre y in the object frame (mm), object yaw (deg))."""
    T_BO = tr.object_matrix()
    L = np.linalg.inv(T_BO) @ T_BS_mm
    return float(L[1, 3]), math.degrees(math.atan2(T_BO[1, 0], T_BO[0, 0]))


def probe(cone: str | None = None, tip_srf=None, moves=(20, 60), seed: int = 0, tip_solimp=None) -> dict:
    physics = Physics() if cone is None else Physics(cone=cone)
    scene = C.blue_scene(physics)
    m = scene.mj_model
    if tip_srf is not None:
        m.pair_solreffriction[list(scene.static.tip_object_pair_ids)] = tip_srf
    if tip_solimp is not None:
        m.pair_solimp[list(scene.static.tip_object_pair_ids)] = tip_solimp
    n_moves = moves[1] + 1
    cfg = C.trial_cfg(n_moves)
    quiet = Randomization(
        friction_rel_sd=0,
        mass_rel_sd=0,
        com_offset_sd_mm=0,
        offset_jitter_mm=0,
        angle_jitter_deg=0,
        perception_noise_scale=0,
    )
    spec = randomize.TrialSpec(
        "planar", experiments.STARTS_W["start1"], experiments.TARGET_W, Placement("face", 0.0, 0.0)
    )
    params = randomize.draw_params(scene, [spec], control.Gains.paper(), quiet, seed)
    noise = C.oracle_noise(params, n_moves)
    job = C.trial_job(jax.tree.map(np.asarray, params), 0)
    prisms = np_push.prism_arrays(scene.prisms)
    tr = np_push.CTrial(
        m,
        dataclasses.asdict(scene.static),
        dataclasses.asdict(cfg),
        np.asarray(frames.work_frame_matrix(), np.float64),
        prisms,
    )
    after = {}  # (move, phase) -> (lateral mm, yaw deg)
    commands = []
    calls = [0]
    follow = tr.follow

    def traced_follow(T0, T1, n):
        follow(T0, T1, n)
        k = calls[0] - 1  # the first call is the initial settle
        calls[0] += 1
        if k >= 0:
            T = np.eye(4)
            T[:3, 3] = tr.d.mocap_pos[tr.st["mocap_id"]] * 1000.0
            after[divmod(k, 4)] = _lateral_in_object(tr, T)

    step = np_push.control_step

    def traced_step(g, state, T_BS, c, T_BT):
        state, out = step(g, state, T_BS, c, T_BT)
        commands.append(float(out["align"]))
        return state, out

    tr.follow = traced_follow
    np_push.control_step = traced_step
    try:
        res = tr.run(job, noise[0])
    finally:
        np_push.control_step = step
    rows = []
    radius = float(scene.static.tip_radius_mm)
    for k in range(moves[0], min(moves[1], res["moves"] - 1)):
        y_prev, yaw_prev = after[(k - 1, 3)]
        y_move, _ = after[(k, 0)]
        y_back, yaw_back = after[(k, 3)]
        contact = y_back - y_move
        rolling = radius * math.radians(yaw_back - yaw_prev)
        rows.append(
            {
                "move": k,
                "v_cmd_mm": commands[k - 1],
                "lateral_move_mm": y_move - y_prev,
                "lateral_contact_mm": contact,
                "rolling_mm": rolling,
                "creep_mm": contact - rolling,
                "offset_mm": y_back,
                **{f"lateral_{p}_mm": after[(k, i)][0] - after[(k, i - 1)][0] for i, p in enumerate(PHASES) if i},
            }
        )
    a = {
        key: float(np.mean([abs(r[key]) for r in rows]))
        for key in ("v_cmd_mm", "lateral_move_mm", "lateral_contact_mm", "rolling_mm", "creep_mm")
    }
    signed = {
        key: float(np.mean([r[key] for r in rows]))
        for key in ("lateral_tap_mm", "lateral_settle_mm", "lateral_back_mm")
    }
    return {
        "cone": physics.cone,
        "tip_solreffriction": tip_srf,
        "tip_solimp": tip_solimp,
        "moves": list(moves),
        "status": int(res["status"]),
        "trial_moves": int(res["moves"]),
        "y_targ_mm": float(res["y_targ_mm"]),
        "mean_abs": a,
        "mean_signed_by_phase": signed,
        "rows": rows,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cone", choices=("pyramidal", "elliptic"), default=None, help="default: Physics()'s")
    ap.add_argument("--tip-solreffriction", type=float, nargs=2, default=None)
    ap.add_argument("--tip-solimp", type=float, nargs=5, default=None)
    ap.add_argument("--from", dest="first", type=int, default=20)
    ap.add_argument("--to", dest="last", type=int, default=60)
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    r = probe(a.cone, a.tip_solreffriction, (a.first, a.last), tip_solimp=a.tip_solimp)
    m = r["mean_abs"]
    print(
        f"cone {r['cone']}, tip solreffriction {a.tip_solreffriction}, tip solimp {a.tip_solimp}: "
        f"moves {a.first}-{a.last} of a {r['trial_moves']}-move trial (y_targ {r['y_targ_mm']:.2f} mm)"
    )
    print(
        f"  mean |v| commanded {m['v_cmd_mm']:.2f} mm, lateral change in the move {m['lateral_move_mm']:.2f} mm, "
        f"in contact {m['lateral_contact_mm']:.2f} mm (rolling {m['rolling_mm']:.2f}, creep {m['creep_mm']:.2f})"
    )
    s = r["mean_signed_by_phase"]
    print(
        f"  signed lateral change by contact phase: tap {s['lateral_tap_mm']:+.2f}, "
        f"settle {s['lateral_settle_mm']:+.2f}, "
        f"back {s['lateral_back_mm']:+.2f} mm"
    )
    if a.out:
        Path(a.out).write_text(json.dumps(r, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
