"""The ``mjdrive`` command line: rollout videos, training and evaluation.

    mjdrive rollout --scene town --route 0 --seconds 40 --out videos/town.mp4
    mjdrive rollout --policy supervisor --route 0 --traffic 20 --out videos/supervisor.mp4
    mjdrive train braking --algo ddqn --seed 0 --out runs/braking_ddqn_seed0
    mjdrive eval supervisor --routes 3 --runs 20

``train`` and ``eval`` take the same task names, those of :mod:`agents.registry`;
each ``eval TASK`` accepts only its own flags. It lives on the learning side
because it wires both: the simulator (``mjdrive``) never imports the learners.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from agents.evaluation.episodes import EVAL_SEED
from agents.learner.loggers import LOGGERS
from agents.registry import REGISTRY, record, trainable
from mjdrive.roads.town import STRAIGHT_ROUTES
from mjdrive.rollout import RolloutConfig, run_rollout


def _size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--size must look like 640x360, got {text!r}") from None
    return width, height


def _threads(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--threads", type=int, default=1,
                        help="torch threads (default %(default)s: two processes with two threads each on two "
                             "cores were measured many times slower)")


def _parallel(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument("--workers", type=int, default=1,
                        help=f"processes to {what} in, one core each (default %(default)s: this process)")
    parser.add_argument("--ray", action="store_true",
                        help=f"{what} on Ray (also when RAY_ADDRESS is set): the cluster ray.init() joins, "
                             "else a local one of --workers CPUs; needs the ray extra")


def _set_threads(threads: int) -> None:
    import torch

    if not 1 <= threads <= 256:
        raise ValueError(f"--threads must be in [1, 256], got {threads}")
    torch.set_num_threads(threads)


# --- rollout ------------------------------------------------------------------------------

def _rollout_parser(sub) -> None:
    defaults = RolloutConfig()
    filmed = sorted(REGISTRY)
    p = sub.add_parser("rollout", allow_abbrev=False, help="drive a route and film it (classical controller or a trained policy)",
                       description="The ego follows a route, driven by the classical controller (pure pursuit "
                                   "steering, PID speed) or by a trained policy; the chase view is written as "
                                   "an H.264 video.")
    p.add_argument("--policy", choices=("classical", *filmed), default="classical",
                   help="who drives: the classical controller or a task's trained policy (the supervisor: seed "
                        "000's two policies combined; pixels: a straight route 3-6) (default %(default)s)")
    p.add_argument("--scene", default=None, help="town or highway (default: the policy's)")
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
    p.add_argument("--checkpoint", default=None, help="a trained policy's file (default: the shipped one)")
    p.add_argument("--braking", default=None, help="supervisor: braking policy file (default: shipped)")
    p.add_argument("--driving", default=None, help="supervisor: driving policy file (default: shipped)")
    p.add_argument("--avoidance", action="store_true",
                   help="highway, multilane: add seed 004's collision-avoidance layer")
    p.add_argument("--shield", action="store_true",
                   help="rays: let the policy choose only among the actions its planner keeps clear longest")
    _threads(p)


def _run_rollout(args) -> int:
    _check_rollout_flags(args)
    _set_threads(args.threads)
    task = None if args.policy == "classical" else record(args.policy)
    route = args.route
    if route is None:
        route = STRAIGHT_ROUTES[0] if args.policy == "pixels" else RolloutConfig.route
    config = RolloutConfig(scene=args.scene or (task.film_scene if task else RolloutConfig.scene), route=route,
                           seconds=args.seconds, out=args.out, width=args.size[0], height=args.size[1],
                           fps=args.fps, seed=args.seed, shadows=args.shadows, sensors=args.sensors,
                           ground_truth=args.ground_truth, traffic=args.traffic, pedestrians=args.pedestrians)
    if task is None:
        print("\n".join(run_rollout(config).lines()))
        return 0
    from agents.film import film

    result = film(task, config, _rollout_policy(task, args))
    for key in ("video", "frames", "decisions", "ended"):
        print(f"{key:12s} {result[key]}")
    return 0


def _check_rollout_flags(args) -> None:
    """A flag that does not apply to the chosen policy is an error that says so."""
    given = {"--checkpoint": args.checkpoint is not None, "--braking": args.braking is not None,
             "--driving": args.driving is not None, "--avoidance": args.avoidance, "--shield": args.shield}
    applies = {"--checkpoint": args.policy not in ("classical", "supervisor"),
               "--braking": args.policy == "supervisor", "--driving": args.policy == "supervisor",
               "--avoidance": args.policy in ("highway", "multilane"), "--shield": args.policy == "rays"}
    wrong = [flag for flag, on in given.items() if on and not applies[flag]]
    if wrong:
        raise ValueError(f"{', '.join(wrong)} does not apply to `mjdrive rollout --policy {args.policy}`")


def _rollout_policy(task, args):
    from agents.evaluation.commands import load_policy

    if task.name == "supervisor":
        from agents.rules.supervisor import BRAKING_POLICY, DRIVING_POLICY, load_supervisor

        return load_supervisor(args.braking or BRAKING_POLICY, args.driving or DRIVING_POLICY)
    policy = load_policy(task, args)
    if args.avoidance:
        from agents.rules.avoidance import AvoidanceConfig, AvoidanceLayer

        policy.actor = AvoidanceLayer(policy.actor, AvoidanceConfig(enabled=True))
    if args.shield:
        from agents.rules.ray_shield import RayShield, shield_config

        policy.actor = RayShield(policy.actor)
        policy.config = shield_config(task.name, policy.config)
    return policy


# --- train --------------------------------------------------------------------------------

def _train_parser(sub) -> None:
    p = sub.add_parser("train", allow_abbrev=False, help="train a task's policy with DQN or Double DQN",
                       description="Train a task's policy with its seed paper's values as defaults: braking or "
                                   "driving (seed 000, Table II), highway (seed 002, Table 3), multilane (seed "
                                   "004), pixels (seed 003) or rays (seed 001). Change any config field with "
                                   "key=value (e.g. dqn.lr=3e-4 task.traffic=0 run.threads=1).")
    p.add_argument("task", choices=trainable())
    p.add_argument("--algo", choices=("dqn", "ddqn"), default="ddqn", help="default %(default)s")
    p.add_argument("--frames", type=int, default=0, help="stop after this many frames (default: run.episodes)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None, help="run directory (default runs/TASK_ALGO_seedS)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out")
    _parallel(p, "collect")
    p.add_argument("--logger", choices=LOGGERS, default=None,
                   help="where the scalars also go, through torchrl's loggers, offline (default run.logger: csv, "
                        "train.csv and eval.csv only)")
    p.add_argument("--device", default=None,
                   help="the learner's device: networks, loss and replay storage (cpu, cuda, cuda:1; "
                        "default run.device, cpu); the worlds stay on the CPU")
    p.add_argument("overrides", nargs="*", metavar="key=value", help="config overrides")


def _run_train(args) -> int:
    from agents.evaluation.report import plot_training
    from agents.learner.train import train
    from mjdrive.configs import parse_overrides

    overrides = parse_overrides(args.overrides)
    if args.frames:
        overrides["run.frames"] = str(args.frames)
    if args.workers != 1:
        overrides["run.workers"] = str(args.workers)
    if args.ray:
        overrides["run.ray"] = "true"
    if args.device is not None:
        overrides["run.device"] = args.device
    if args.logger is not None:
        overrides["run.logger"] = args.logger
    out = Path(args.out or f"runs/{args.task}_{args.algo}_seed{args.seed}")
    command = "mjdrive " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[1:] else ""
    result = train(args.task, args.algo, args.seed, out, overrides, command=command, resume=args.resume)
    plot_training(out / "training.png", {out.name: out / "train.csv"}, f"{args.task} {args.algo} seed {args.seed}")
    print(f"run          {result.out}")
    print(f"frames       {result.frames}  episodes {result.episodes}  in {result.seconds / 60:.1f} min")
    print("last eval    " + "  ".join(f"{k} {v:.3g}" for k, v in result.last_eval.items()))
    print(f"policy       {out / 'policy.pt'} (best evaluation: {out / 'best.pt'})")
    return 0


# --- eval ---------------------------------------------------------------------------------

def _eval_parser(sub) -> dict[str, argparse.ArgumentParser]:
    p = sub.add_parser("eval", allow_abbrev=False, help="evaluate a task's policy: seed 000's Table 3, seed 002's density sweep, "
                                    "seed 004's layer, seeds 003 and 001 beside random actions",
                       description="Evaluate a policy on episodes drawn from --seed, which no training run or "
                                   "test uses. Each task takes its own flags: see `mjdrive eval TASK --help`.")
    tasks = p.add_subparsers(dest="task", required=True, metavar="TASK")
    parsers = {}
    for name, task in sorted(REGISTRY.items()):
        summary = task.summary or f"the {name} policy's episodes"
        q = tasks.add_parser(name, help=summary, description=f"Evaluate {summary}.", allow_abbrev=False)
        task.evaluation.add_arguments(q)
        q.add_argument("--seed", type=int, default=EVAL_SEED,
                       help="the seed the evaluation episodes are drawn from (default %(default)s)")
        _threads(q)
        _parallel(q, "run the episodes")
        parsers[name] = q
    return parsers


def _run_eval(args) -> int:
    from agents.evaluation.workers import EpisodeRunner

    _set_threads(args.threads)
    task = record(args.task)
    with EpisodeRunner(args.workers, args.ray) as runner:
        print(task.evaluation.run(task, args, runner))
    return 0


def _not_applying(flags: list[str], task: str, parsers: dict[str, argparse.ArgumentParser]) -> str:
    """Why ``flags`` are refused by `mjdrive eval TASK`: the tasks each one belongs to, if any."""
    parts = []
    for flag in flags:
        name = flag.split("=")[0]
        owners = [n for n, p in parsers.items() if name in p._option_string_actions]
        where = f" (a flag of: {', '.join(owners)})" if owners else ""
        parts.append(f"{name}{where}")
    return f"{', '.join(parts)} does not apply to `mjdrive eval {task}`; see `mjdrive eval {task} --help`"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="mjdrive", description=__doc__.splitlines()[0], allow_abbrev=False)
    sub = parser.add_subparsers(dest="command", required=True)
    _rollout_parser(sub)
    _train_parser(sub)
    eval_parsers = _eval_parser(sub)
    args, extra = parser.parse_known_args(argv)
    if args.command == "eval" and extra:
        parser.error(_not_applying([e for e in extra if e.startswith("-")] or extra, args.task, eval_parsers))
    # key=value overrides may also follow the options (argparse stops a positional list at the first option).
    stray = [e for e in extra if args.command != "train" or e.startswith("-") or "=" not in e]
    if stray:
        parser.error(f"unrecognized arguments: {' '.join(stray)}")
    if extra:
        args.overrides = [*args.overrides, *extra]
    run = {"rollout": _run_rollout, "train": _run_train, "eval": _run_eval}[args.command]
    try:
        return run(args)
    except (ValueError, IndexError, OSError, ImportError) as error:
        print(f"mjdrive {args.command}: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
