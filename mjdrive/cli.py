"""The ``mjdrive`` command line.

    mjdrive rollout --scene town --route 0 --seconds 40 --out videos/town.mp4
"""

from __future__ import annotations

import argparse
import sys

from mjdrive.rollout import RolloutConfig, run_rollout


def _size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--size must look like 640x360, got {text!r}") from None
    return width, height


def _rollout_parser(sub) -> None:
    defaults = RolloutConfig()
    p = sub.add_parser("rollout", help="drive a route with the classical controller and film it",
                       description="The ego follows a route (pure pursuit steering, PID speed); "
                                   "the chase view is written as an H.264 video.")
    p.add_argument("--scene", default=defaults.scene, help="town or highway (default %(default)s)")
    p.add_argument("--route", type=int, default=defaults.route, help="route index (default %(default)s)")
    p.add_argument("--seconds", type=float, default=defaults.seconds,
                   help="simulated seconds to film (default %(default)s)")
    p.add_argument("--out", default=defaults.out, help="output video path (default %(default)s)")
    p.add_argument("--size", type=_size, default=(defaults.width, defaults.height),
                   help="WxH in pixels, even numbers (default 640x360)")
    p.add_argument("--fps", type=float, default=defaults.fps, help="frames per second (default %(default)s)")
    p.add_argument("--seed", type=int, default=defaults.seed, help="scenery seed (default %(default)s)")
    p.add_argument("--shadows", action="store_true", help="render shadows (about 3x slower on a CPU)")
    p.add_argument("--sensors", action="store_true",
                   help="tile segmentation, depth, obstacle masks and d_obs beside the chase view")
    p.add_argument("--traffic", type=int, default=defaults.traffic,
                   help="other vehicles: IDM + MOBIL on the highway, routes and traffic lights in town")
    p.add_argument("--pedestrians", type=int, default=defaults.pedestrians,
                   help="walkers on the town's sidewalks, crossing at crosswalks")
    p.add_argument("--ground-truth", action="store_true",
                   help="with --sensors: also show d_obs computed from the poses")


def _run_rollout(args) -> int:
    config = RolloutConfig(scene=args.scene, route=args.route, seconds=args.seconds, out=args.out,
                           width=args.size[0], height=args.size[1], fps=args.fps, seed=args.seed,
                           shadows=args.shadows, sensors=args.sensors, ground_truth=args.ground_truth,
                           traffic=args.traffic, pedestrians=args.pedestrians)
    summary = run_rollout(config)
    print("\n".join(summary.lines()))
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="mjdrive", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    _rollout_parser(sub)
    args = parser.parse_args(argv)
    try:
        return _run_rollout(args)
    except (ValueError, IndexError, OSError) as error:
        print(f"mjdrive {args.command}: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
