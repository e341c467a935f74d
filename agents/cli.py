"""The ``mjdrive`` command line: rollout videos, training and evaluation.

    mjdrive rollout --scene town --route 0 --seconds 40 --out videos/town.mp4
    mjdrive rollout --policy supervisor --route 0 --traffic 20 --out videos/supervisor.mp4
    mjdrive train braking --algo ddqn --seed 0 --out runs/braking_ddqn_seed0
    mjdrive eval --policy supervisor --routes 3 --runs 20 --seed 0

It lives on the learning side because it wires both: the simulator
(``mjdrive``) never imports the learners (``agents``).
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from mjdrive.roads.town import STRAIGHT_ROUTES
from mjdrive.rollout import RolloutConfig, run_rollout


def _size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--size must look like 640x360, got {text!r}") from None
    return width, height


def _rollout_parser(sub) -> None:
    defaults = RolloutConfig()
    p = sub.add_parser("rollout", help="drive a route and film it (classical controller or trained supervisor)",
                       description="The ego follows a route, driven by the classical controller (pure pursuit "
                                   "steering, PID speed) or by the trained supervisor; the chase view is "
                                   "written as an H.264 video.")
    p.add_argument("--scene", default=None,
                   help="town or highway (default: highway for the highway policies, else town)")
    p.add_argument("--route", type=int, default=None,
                   help=f"route index (default {defaults.route}; for --policy pixels the first straight route, 3)")
    p.add_argument("--seconds", type=float, default=defaults.seconds,
                   help="simulated seconds to film (default %(default)s)")
    p.add_argument("--out", default=defaults.out, help="output video path (default %(default)s)")
    p.add_argument("--size", type=_size, default=(defaults.width, defaults.height),
                   help="WxH in pixels, even numbers (default 640x360)")
    p.add_argument("--fps", type=float, default=defaults.fps, help="frames per second (default %(default)s)")
    p.add_argument("--seed", type=int, default=defaults.seed, help="scenery and traffic seed (default %(default)s)")
    p.add_argument("--shadows", action="store_true", help="render shadows (about 3x slower on a CPU)")
    p.add_argument("--sensors", action="store_true",
                   help="tile segmentation, depth, obstacle masks and d_obs beside the chase view")
    p.add_argument("--traffic", type=int, default=defaults.traffic,
                   help="other vehicles: IDM + MOBIL on the highway, routes and traffic lights in town")
    p.add_argument("--pedestrians", type=int, default=defaults.pedestrians,
                   help="walkers on the town's sidewalks, crossing at crosswalks")
    p.add_argument("--ground-truth", action="store_true",
                   help="with --sensors: also show d_obs computed from the poses")
    p.add_argument("--policy", choices=("classical", "supervisor", "highway", "multilane", "pixels", "rays"),
                   default="classical",
                   help="who drives: the classical controller, the trained supervisor (town), a trained "
                        "highway (seed 002) or multilane (seed 004) policy, the camera steering policy (seed 003, "
                        "a straight route 3-6) or the ray destination seeker (seed 001) (default %(default)s)")
    p.add_argument("--checkpoint", default=None,
                   help="highway/multilane/pixels/rays: policy file (default: shipped)")
    p.add_argument("--safety", action="store_true", help="highway/multilane: add the collision-avoidance layer")
    _policy_paths(p)


def _policy_paths(p) -> None:
    from agents.drive import BRAKING_POLICY, DRIVING_POLICY

    p.add_argument("--braking", default=str(BRAKING_POLICY), help="braking policy file (default: shipped)")
    p.add_argument("--driving", default=str(DRIVING_POLICY), help="driving policy file (default: shipped)")


def _run_rollout(args) -> int:
    highway_policy = args.policy in ("highway", "multilane")
    scene = args.scene or ("highway" if highway_policy else RolloutConfig.scene)
    route = args.route
    if route is None:
        route = STRAIGHT_ROUTES[0] if args.policy == "pixels" else RolloutConfig.route
    config = RolloutConfig(scene=scene, route=route, seconds=args.seconds, out=args.out,
                           width=args.size[0], height=args.size[1], fps=args.fps, seed=args.seed,
                           shadows=args.shadows, sensors=args.sensors, ground_truth=args.ground_truth,
                           traffic=args.traffic, pedestrians=args.pedestrians)
    if highway_policy:
        from agents.film import film_highway
        from agents.highway_eval import HighwayPolicy
        from agents.safety import SafetyLayerConfig

        policy = HighwayPolicy.load(args.policy, args.checkpoint)
        result = film_highway(config, policy, SafetyLayerConfig(enabled=args.safety))
        for key in ("video", "frames", "decisions", "ended"):
            print(f"{key:12s} {result[key]}")
        return 0
    if args.policy in ("pixels", "rays"):
        from agents.film import film_sensor_policy
        from agents.sensor_eval import SensorPolicy

        result = film_sensor_policy(config, SensorPolicy.load(args.policy, args.checkpoint))
        for key in ("video", "frames", "decisions", "ended"):
            print(f"{key:12s} {result[key]}")
        return 0
    if args.policy == "supervisor":
        from agents.drive import film_supervisor, load_supervisor

        result = film_supervisor(config, load_supervisor(args.braking, args.driving))
        for key in ("video", "frames", "steps", "ended"):
            print(f"{key:12s} {result[key]}")
        return 0
    summary = run_rollout(config)
    print("\n".join(summary.lines()))
    return 0


def _train_parser(sub) -> None:
    from agents.config import TRAIN_CONFIGS

    p = sub.add_parser("train", help="train a task's policy with DQN or Double DQN",
                       description="Train a policy: braking or driving (seed 000, Table II defaults), highway "
                                   "(seed 002, Table 3) or multilane (seed 004). Change any config field with "
                                   "key=value (e.g. dqn.lr=3e-4 task.traffic=0).")
    p.add_argument("task", choices=sorted(TRAIN_CONFIGS))
    p.add_argument("--algo", choices=("dqn", "ddqn"), default="ddqn", help="default %(default)s")
    p.add_argument("--frames", type=int, default=0, help="stop after this many frames (default: run.episodes)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None, help="run directory (default runs/TASK_ALGO_seedS)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out")
    p.add_argument("overrides", nargs="*", metavar="key=value", help="config overrides")


def _run_train(args) -> int:
    from agents.report import plot_training
    from agents.train import train
    from mjdrive.configs import parse_overrides

    overrides = parse_overrides(args.overrides)
    if args.frames:
        overrides["run.frames"] = str(args.frames)
    out = Path(args.out or f"runs/{args.task}_{args.algo}_seed{args.seed}")
    command = "mjdrive " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[1:] else ""
    result = train(args.task, args.algo, args.seed, out, overrides, command=command, resume=args.resume)
    plot_training(out / "training.png", {out.name: out / "train.csv"}, f"{args.task} {args.algo} seed {args.seed}")
    print(f"run          {result.out}")
    print(f"frames       {result.frames}  episodes {result.episodes}  in {result.seconds / 60:.1f} min")
    print("last eval    " + "  ".join(f"{k} {v:.3g}" for k, v in result.last_eval.items()))
    print(f"policy       {out / 'policy.pt'} (best evaluation: {out / 'best.pt'})")
    return 0


def _eval_parser(sub) -> None:
    from agents.evaluate import POLICIES

    p = sub.add_parser("eval", help="evaluate a policy: seed 000's Table 3, seed 002's density sweep, seed 004's "
                                    "safety layer",
                       description="town (default): drive the town's routes (or face random placements, for "
                                   "braking) and print success, collisions, mean |d| and mean |phi|; write PNG "
                                   "plots. highway: seed 002's evaluation at each traffic density, beside the "
                                   "paper's Tables 4-7. multilane: seed 004's collisions per episode without and "
                                   "with the collision-avoidance layer. pixels (seed 003) and rays (seed 001): "
                                   "collision rate, lane deviation, episode length and return, or reaching the "
                                   "destination, beside a uniform-random policy on the same episodes.")
    p.add_argument("task", nargs="?", choices=("town", "highway", "multilane", "pixels", "rays"), default="town")
    p.add_argument("--policy", choices=POLICIES, default="supervisor", help="town: who drives")
    p.add_argument("--routes", type=int, default=3, help="the first N town routes (default %(default)s)")
    p.add_argument("--runs", type=int, default=20, help="runs per route (default %(default)s)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--traffic", type=int, default=20, help="other cars in town (default %(default)s)")
    p.add_argument("--pedestrians", type=int, default=30, help="walkers in town (default %(default)s)")
    p.add_argument("--safety", action="store_true", help="supervisor: add the rule-based time-to-collision brake")
    p.add_argument("--plots", default="runs/eval", help="folder for the PNG plots (default %(default)s)")
    p.add_argument("--checkpoint", default=None,
                   help="highway/multilane/pixels/rays: policy file (default: shipped)")
    p.add_argument("--random", action="store_true", help="highway/multilane: uniform-random meta-actions")
    p.add_argument("--latency", action="store_true",
                   help="pixels: also time greedy inference per frame on one thread")
    p.add_argument("--densities", type=int, nargs="+", default=[20, 40, 60, 80],
                   help="highway: traffic counts (default %(default)s)")
    p.add_argument("--episodes", type=int, default=100,
                   help="highway/multilane: episodes per density (default %(default)s; the first 20 are "
                        "also reported alone, as seed 002 does); pixels/rays: episodes per policy")
    _policy_paths(p)


def _run_highway_eval(args) -> int:
    from agents.highway_eval import EVAL_SEED, HighwayPolicy, density_sweep, density_table, safety_rows, safety_table
    from agents.safety import SafetyLayerConfig

    if args.episodes < 1:
        raise ValueError(f"--episodes must be at least 1, got {args.episodes}")
    if any(not 0 <= n <= 200 for n in args.densities):
        raise ValueError(f"--densities must be vehicle counts in [0, 200], got {args.densities}")
    policy = HighwayPolicy.load(args.task, args.checkpoint, args.random)
    seed = EVAL_SEED + args.seed
    print(f"policy       {policy.label}")
    if args.task == "highway":
        print(density_table(density_sweep(policy, tuple(args.densities), args.episodes, seed)))
        if args.safety:  # at the highest density asked for
            rows = safety_rows(policy, args.episodes, seed, vehicles=max(args.densities))
            print(f"safety layer at {max(args.densities)} vehicles")
            print(safety_table(rows, policy.label))
    else:
        print(safety_table(safety_rows(policy, args.episodes, seed, SafetyLayerConfig(enabled=True)), policy.label))
    return 0


def _run_sensor_eval(args) -> int:
    from agents.sensor_eval import EVAL_SEED, SensorPolicy, SensorRow, pixel_latency, run_policy, table

    if args.episodes < 1:
        raise ValueError(f"--episodes must be at least 1, got {args.episodes}")
    seed = EVAL_SEED + args.seed
    trained = SensorPolicy.load(args.task, args.checkpoint)
    # The baseline acts in the same task config, so both meet the same episodes.
    random = SensorPolicy(args.task, None, trained.config, "uniform random")
    rows = [SensorRow.of(args.task, p.label, run_policy(p, args.episodes, seed)) for p in (trained, random)]
    print(table(args.task, rows))
    if args.latency and args.task == "pixels":
        latency = pixel_latency(trained)
        print(f"latency      {latency.total_ms:.2f} ms per frame on one thread (render {latency.render_ms:.2f} ms, "
              f"network {latency.network_ms:.2f} ms; median of {latency.frames} frames; seed 003's budget 50 ms)")
    return 0


def _run_eval(args) -> int:
    if args.task in ("pixels", "rays"):
        return _run_sensor_eval(args)
    if args.task != "town":
        return _run_highway_eval(args)
    from agents.evaluate import evaluate_policy, summarise
    from agents.report import plot_d_phi, plot_trajectory, table
    from agents.supervisor import SafetyConfig

    safety = SafetyConfig(enabled=args.safety)
    task, results, period, routes = evaluate_policy(
        args.policy, args.routes, args.runs, args.seed, args.braking, args.driving, safety,
        args.traffic, args.pedestrians)
    rows = [(label, summarise(task, episodes)) for label, episodes in results]
    if len(rows) > 1:
        rows.append(("all", summarise(task, [e for _, eps in results for e in eps])))
    print(table(rows, task))
    plots = Path(args.plots)
    for k, (label, episodes) in enumerate(results):
        if task == "driving":
            plot_trajectory(plots / f"{args.policy}_trajectory_route{k}.png", routes[label], episodes,
                            f"{args.policy}, route {label}")
            plot_d_phi(plots / f"{args.policy}_d_phi_route{k}.png", episodes, period,
                       f"{args.policy}, route {label}")
    if task == "driving":
        print(f"plots        {plots}/{args.policy}_trajectory_route*.png, {args.policy}_d_phi_route*.png")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="mjdrive", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    _rollout_parser(sub)
    _train_parser(sub)
    _eval_parser(sub)
    args, extra = parser.parse_known_args(argv)
    # key=value overrides may also follow the options (argparse stops a positional list at the first option).
    stray = [e for e in extra if args.command != "train" or e.startswith("-") or "=" not in e]
    if stray:
        parser.error(f"unrecognized arguments: {' '.join(stray)}")
    if extra:
        args.overrides = [*args.overrides, *extra]
    run = {"rollout": _run_rollout, "train": _run_train, "eval": _run_eval}[args.command]
    try:
        return run(args)
    except (ValueError, IndexError, OSError) as error:
        print(f"mjdrive {args.command}: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
