"""How often is the instrument's tip hidden by the surgeon's hand from every camera position?

For each seed the scripted surgeon (fixed difficulty, scenes.worlds.surgeon) is replayed at the
endoscope's frame rate, without physics or rendering.  At every frame the straight lines from the
tool's tip to a 41 x 31 grid of lens positions over the magnet's whole region on the wall are
tested against the hand's boxes and the forearm (scenes.worlds.occlusion).  A frame in which
every line is blocked is out of view for any follower: wherever the magnet put the camera, the
hand hides the tip.  So 1 - hidden_everywhere_share bounds the tool's in_view_share (issue 11's
goal: >= 0.999) from above, for the same seed and duration as `therblig bench endoscope`.

It also reports the share hidden from straight above the tip (where a centred camera looks from),
and the share hidden from everywhere by the hand *or* the organs (kidney, hilum, bowel loops: a
tip that dips behind or into tissue); the bound uses the latter.

examples:
  therblig bench endoscope-occlusion                     (seeds 0,1,2; 30 s each)
  therblig bench endoscope-occlusion --seeds 0,7 --duration 15 --json
"""

from __future__ import annotations

import argparse

import numpy as np

from benchmarks.endoscope import _seeds
from common.files import to_json


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seeds", default="0,1,2", help="comma-separated surgeon seeds (default 0,1,2)")
    parser.add_argument("--duration", type=float, default=30.0, help="seconds per seed (default 30)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    from sweeps import options

    options.add_arguments(parser, unit="seed")


def hidden_shares(seed: int, duration_s: float) -> dict:
    """The tool tip's hidden-from-everywhere and hidden-from-above shares over one seed's frames."""
    from scenes.scenarios.endoscope_follow import FRAME_HZ, MAGNET_REGION
    from scenes.sim.magnetic_camera import COUPLING
    from scenes.worlds.abdomen import WALL_Z
    from scenes.worlds.occlusion import HandOcclusion
    from scenes.worlds.surgeon import ScriptedSurgeon

    surgeon = ScriptedSurgeon(seed, duration_s)
    times = np.arange(0.0, duration_s, 1.0 / FRAME_HZ)
    lens_z = WALL_Z - COUPLING.camera_size[2]
    everywhere = above = with_organs = 0
    with HandOcclusion(MAGNET_REGION, lens_z) as anywhere, HandOcclusion(MAGNET_REGION, lens_z, grid=(1, 1)) as top, \
            HandOcclusion(MAGNET_REGION, lens_z, organs=True) as tissue:
        for t in times:
            tip, palm = surgeon.tool_tip(t), surgeon.hand(t)
            everywhere += anywhere.visible_share(palm, tip) == 0.0
            with_organs += tissue.visible_share(palm, tip) == 0.0
            top.lenses[:] = (tip[0], tip[1], lens_z)
            above += top.visible_share(palm, tip) == 0.0
    n = len(times)
    return {"seed": seed, "frames": n, "hidden_everywhere": int(everywhere),
            "hidden_everywhere_share": round(everywhere / n, 4), "hidden_from_above_share": round(above / n, 4),
            "hidden_everywhere_with_organs_share": round(with_organs / n, 4),
            "tool_in_view_share_bound": round(1.0 - with_organs / n, 4)}


def main(args: argparse.Namespace) -> int:
    from scenes.scenarios.endoscope_follow import check_request
    from sweeps import options
    from sweeps.executor import Unit, run_units

    seeds = _seeds(args.seeds)
    for seed in seeds:
        check_request(seed, "tool", args.duration, "overview")
    options.check(args)
    outcomes = run_units([Unit(seed, hidden_shares, (seed, float(args.duration))) for seed in seeds],
                         listener=options.listener(args, "bench endoscope-occlusion"), **options.execution(args))
    broken = [f"seed {o.key}: {o.error}" for o in outcomes if not o.ok]
    if broken:
        raise RuntimeError("occlusion runs failed on both attempts: " + "; ".join(broken))
    rows = [o.value for o in outcomes]
    if args.json:
        print(to_json({"benchmark": "endoscope-occlusion", "duration_s": args.duration, "seeds": rows}))
        return 0
    print(f"tool tip hidden from every lens position over the magnet region ({args.duration:g} s per seed, at the frame rate)")
    print(f"{'seed':>6s}{'frames':>8s}{'hand, everywhere':>18s}{'hand, from above':>18s}{'hand+organs, everywhere':>25s}"
          f"{'in-view bound':>15s}")
    for r in rows:
        print(f"{r['seed']:>6d}{r['frames']:>8d}{r['hidden_everywhere_share']:>18}{r['hidden_from_above_share']:>18}"
              f"{r['hidden_everywhere_with_organs_share']:>25}{r['tool_in_view_share_bound']:>15}")
    return 0
