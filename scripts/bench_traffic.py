"""Traffic speed: simulated seconds per CPU second, mjdrive against highway-env and
against its own physics-only limit.

The ego plus 20, 40, 60 and 80 vehicles on a straight 3-lane highway, timed
with ``time.process_time()`` (CPU time of this process), everything in the
same run: within each case the three take turns, one simulated second each
(who goes first alternates), so that all see the same machine and the ratios
compare like with like on a noisy one.

- mjdrive: the full loop of :class:`mjdrive.world.World` with highway traffic:
  the rigid-body ego (MuJoCo, 0.005 s physics steps) driven by
  :class:`~mjdrive.controllers.RouteFollower` (pure pursuit, PI speed control,
  IDM on its leader) and N kinematic cars (IDM + MOBIL) advanced once per
  control period. The ego starts in the middle lane; it is reset (new seed)
  when it nears the end of the 3000 m road. Collisions of the ego are counted.
- highway-env (``pip install -c constraints.txt -e '.[bench]'``): ``env.step``
  with the IDLE action (1 of DiscreteMetaAction), lanes_count 3,
  vehicles_count N, no rendering; reset on crash or termination, the
  simulated seconds keep counting (each step is 1 / policy_frequency s).
- physics-only: what the mjdrive loop would reach if its Python cost nothing.
  The same compiled world (ego + the same N kinematic cars, which start where
  the traffic spawned them, the same collision filter), ``mj_step`` only at
  the same control period; the ego holds fixed controls, and a stand-in moves
  the cars each period (straight ahead at their spawn speeds, mocap_pos and
  mocap_quat written). The mjdrive loop's share of this limit is the
  percentage in the table.

Two configurations:

  highway-v0       simulation_frequency 15 Hz, policy_frequency 1 Hz;
                   mjdrive control_period 0.065 s (13 physics steps: 15.4 Hz,
                   the nearest multiple of the 0.005 s physics step)
  highway-fast-v0  simulation_frequency 5 Hz, policy_frequency 1 Hz;
                   mjdrive control_period 0.2 s

World construction, the first reset and a 2 s warm-up drive are not timed on
either side; later resets are. Rerun with:

    python scripts/bench_traffic.py [--seconds 40] [--counts 20 40 60 80] [--repeats 1]

With ``--repeats`` > 1 every number is the median over the repeats (the ratio
is the median of the per-repeat ratios).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time
from dataclasses import dataclass

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # highway-env imports pygame: no window
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import mjdrive  # noqa: E402,F401  (first: sets MUJOCO_GL)
import mujoco  # noqa: E402
from mjdrive.controllers import FollowerConfig, RouteFollower  # noqa: E402
from mjdrive.roads import HighwayConfig, make_highway  # noqa: E402
from mjdrive.traffic import HighwayTrafficConfig  # noqa: E402
from mjdrive.vehicle import Controls  # noqa: E402
from mjdrive.world import World  # noqa: E402

ROAD_LENGTH = 3000.0   # m, mjdrive's straight highway
START_S = 100.0        # m, where the ego starts
END_MARGIN = 700.0     # m: reset once the ego is this close to the end (traffic spawns up to 600 m ahead)
CRUISE_SPEED = 22.0    # m/s
IDLE = 1               # DiscreteMetaAction: LANE_LEFT, IDLE, LANE_RIGHT, FASTER, SLOWER
WARMUP = 2.0           # simulated s each side runs, untimed, before each case's timing
CHUNK = 1.0            # simulated s per turn when the sides take turns (one highway-env step)
PHYSICS_ONLY_CONTROLS = Controls(throttle=0.15)  # the physics-only ego's fixed pedal: 20-22 m/s, near cruise

LOOP_TARGET = 150.0     # simulated s per CPU s of the highway-v0 loop at 80 vehicles
SHARE_TARGET = 75.0     # % of the physics-only limit it must reach there

INSTALL = "pip install -c constraints.txt -e '.[bench]'"


@dataclass(frozen=True)
class Case:
    env_id: str
    simulation_frequency: int
    control_period: float  # mjdrive's, s
    target: float          # required mjdrive / highway-env ratio at 80 vehicles
    reference: dict        # the issue's highway-env 1.12.1 numbers on this machine, CPU to itself


CASES = (
    Case("highway-v0", 15, 0.065, 60.0, {20: 18.8, 40: 7.9, 60: 4.0, 80: 2.4}),
    Case("highway-fast-v0", 5, 0.2, 10.0, {20: 52.5, 40: 21.1, 60: 10.0, 80: 7.2}),
)


# --- mjdrive ----------------------------------------------------------------------------------

class MjdriveRun:
    """One mjdrive world with ``vehicles`` traffic cars, built once, reused across repeats."""

    def __init__(self, network, vehicles: int, control_period: float):
        self.world = World(network, traffic=HighwayTrafficConfig(vehicles=vehicles),
                           control_period=control_period)
        self.seed = 0

    def _reset(self) -> None:
        self.world.reset(route=1, s=START_S, speed=20.0, seed=self.seed)  # route 1: middle lane
        self.seed += 1
        self.follower = RouteFollower(self.world.route, self.world.car.params,
                                      FollowerConfig(cruise_speed=CRUISE_SPEED))
        self.touching = False

    def begin(self, warmup: float) -> None:
        """Reset and drive ``warmup`` simulated seconds (untimed); zero the counters."""
        self._reset()
        self.simulated, self.collisions, self.resets = 0.0, 0, 0
        self.run_until(warmup)
        self.simulated, self.collisions, self.resets = 0.0, 0, 0

    def run_until(self, until: float) -> None:
        """Step until ``until`` simulated seconds since :meth:`begin` (the last period may overshoot)."""
        world = self.world
        while self.simulated < until - 1e-9:
            if world.progress > world.route.length - END_MARGIN:
                self._reset()
                self.resets += 1
            state = world.frenet()
            pose, speed = world.car.pose(world.data), world.car.speed(world.data)
            world.step(self.follower(pose, speed, state.s[0], world.control_period, world.traffic.ego_leader))
            self.simulated += world.control_period
            hit = world.contacts.collided
            self.collisions += hit and not self.touching  # impacts, not the periods they last
            self.touching = hit


class PhysicsOnlyRun:
    """The physics-only limit of a :class:`MjdriveRun` with the same ``vehicles`` and
    ``control_period``: its own world of the same model, ``mj_step`` only."""

    def __init__(self, network, vehicles: int, control_period: float):
        self.world = World(network, traffic=HighwayTrafficConfig(vehicles=vehicles),
                           control_period=control_period)
        self.seed = 0

    def _reset(self) -> None:
        """The world as :class:`MjdriveRun` resets it; then the traffic model stops."""
        world = self.world
        world.reset(route=1, s=START_S, speed=20.0, seed=self.seed)
        self.seed += 1
        world.car.apply(world.data, PHYSICS_ONLY_CONTROLS)
        rows = world.road_users.car_rows
        self.rows = rows[world.traffic.active]
        self.x = world.data.mocap_pos[self.rows, 0].copy()  # m, along the straight road
        self.speed = world.traffic.speed[world.traffic.active].copy()  # m/s, held
        self.quat = world.data.mocap_quat[self.rows].copy()

    def begin(self, warmup: float) -> None:
        """Reset and run ``warmup`` simulated seconds (untimed); zero the counters."""
        self._reset()
        self.simulated, self.resets = 0.0, 0
        self.run_until(warmup)
        self.simulated, self.resets = 0.0, 0

    def run_until(self, until: float) -> None:
        """Step until ``until`` simulated seconds since :meth:`begin` (the last period may overshoot)."""
        world, data = self.world, self.world.data
        period = world.control_period
        if world.car.position(data)[0] > ROAD_LENGTH - END_MARGIN:  # x is s on the straight road
            self._reset()  # checked once per call: the ego drives less than 40 m in a second
            self.resets += 1
        while self.simulated < until - 1e-9:
            self.x += self.speed * period  # the stand-in traffic update
            data.mocap_pos[self.rows, 0] = self.x
            data.mocap_quat[self.rows] = self.quat
            mujoco.mj_step(world.model, data, nstep=world.n_substeps)
            self.simulated += period


# --- highway-env -----------------------------------------------------------------------------

def import_highway_env():
    """(gymnasium, highway-env version) or (None, reason)."""
    try:
        from importlib.metadata import version

        import gymnasium
        import highway_env  # noqa: F401  (registers the environments)
        return gymnasium, version("highway-env")
    except Exception as error:  # noqa: BLE001  (report whatever stops it)
        return None, f"{type(error).__name__}: {error}"


class HighwayEnvRun:
    """One highway-env environment with ``vehicles`` other vehicles, reused across repeats."""

    def __init__(self, gymnasium, case: Case, vehicles: int, seconds: float, warmup: float):
        config = {
            "lanes_count": 3,
            "vehicles_count": vehicles,
            "simulation_frequency": case.simulation_frequency,
            "policy_frequency": 1,
            # Long enough for the whole case; its 10 km road lasts ~300 s at 30 m/s, so
            # longer cases are cut into episodes (the ego would leave the road).
            "duration": min(seconds, 300.0) + warmup + 1.0,
            "offscreen_rendering": False,
        }
        self.env = gymnasium.make(case.env_id, render_mode=None, config=config)
        self.policy_period = 1.0 / config["policy_frequency"]
        self.seed = 0
        actions = self.env.unwrapped.action_type.actions_indexes
        assert actions["IDLE"] == IDLE, actions
        self.pending_reset = False

    def _reset(self) -> None:
        self.env.reset(seed=self.seed)
        self.seed += 1
        self.pending_reset = False

    def begin(self, warmup: float) -> None:
        self._reset()
        self.simulated, self.crashes, self.resets = 0.0, 0, 0
        self.run_until(warmup)
        if self.pending_reset:
            self._reset()
        self.simulated, self.crashes, self.resets = 0.0, 0, 0

    def run_until(self, until: float) -> None:
        while self.simulated < until - 1e-9:
            if self.pending_reset:  # done here, not after the step: none after the case's last step
                self._reset()
                self.resets += 1
            _, _, terminated, truncated, info = self.env.step(IDLE)
            self.simulated += self.policy_period
            if terminated or truncated:
                self.crashes += bool(info.get("crashed", False))
                self.pending_reset = True


def measure(runs: dict, seconds: float, warmup: float, chunk: float, flip: bool) -> dict:
    """Simulated s per CPU s of each run, interleaved ``chunk`` simulated seconds at a time,
    so that every side sees the same machine; returns {side: rate}."""
    for run in runs.values():
        run.begin(warmup)
    cpu = dict.fromkeys(runs, 0.0)
    sides = list(runs)
    for k in range(1, math.ceil(seconds / chunk - 1e-9) + 1):
        until = min(k * chunk, seconds)
        for side in (sides[::-1] if (k + flip) % 2 else sides):  # alternate who goes first
            start = time.process_time()
            runs[side].run_until(until)
            cpu[side] += time.process_time() - start
    return {side: runs[side].simulated / cpu[side] for side in runs}


# --- the run ------------------------------------------------------------------------------

def median(values):
    return statistics.median(values) if values else float("nan")


def growth_exponent(counts, rates) -> float:
    """Exponent k of CPU cost ~ N^k between the smallest and largest count (1 = linear)."""
    (n0, r0), (n1, r1) = min(zip(counts, rates)), max(zip(counts, rates))
    return math.log(r0 / r1) / math.log(n1 / n0)


def linear_fit(counts, rates) -> tuple[float, float]:
    """Least-squares CPU ms per simulated s = a + b N: (a, b) in ms and ms per vehicle."""
    costs = [1000.0 / r for r in rates]
    n_mean, c_mean = statistics.fmean(counts), statistics.fmean(costs)
    slope = (sum((n - n_mean) * (c - c_mean) for n, c in zip(counts, costs))
             / sum((n - n_mean) ** 2 for n in counts))
    return c_mean - slope * n_mean, slope


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=40.0, help="simulated seconds per case")
    parser.add_argument("--counts", type=int, nargs="+", default=[20, 40, 60, 80], help="traffic vehicles")
    parser.add_argument("--repeats", type=int, default=1, help="runs per case; the median is reported")
    args = parser.parse_args()
    counts = sorted(set(args.counts))
    if counts[0] < 1 or args.seconds <= 0 or args.repeats < 1:
        parser.error("--counts must be >= 1, --seconds > 0 and --repeats >= 1")

    gymnasium, hw_version = import_highway_env()
    if gymnasium is None:
        print(f"highway-env did not import ({hw_version}); install it with: {INSTALL}")
        print("only mjdrive is measured; the ratio column uses the issue's reference numbers instead")

    network = make_highway(HighwayConfig(length=ROAD_LENGTH, curve_angle=0.0))
    mj_runs = {(c.env_id, n): MjdriveRun(network, n, c.control_period) for c in CASES for n in counts}
    physics_runs = {(c.env_id, n): PhysicsOnlyRun(network, n, c.control_period) for c in CASES for n in counts}
    hw_runs = ({(c.env_id, n): HighwayEnvRun(gymnasium, c, n, args.seconds, WARMUP)
                for c in CASES for n in counts} if gymnasium else {})
    results = {key: {"mj": [], "hw": [], "ratio": [], "physics": [], "share": [], "collisions": 0,
                     "crashes": 0, "mj_resets": 0, "hw_resets": 0} for key in mj_runs}
    wall = time.perf_counter()
    for repeat in range(args.repeats):
        for case in CASES:
            for n in counts:
                key, out = (case.env_id, n), results[(case.env_id, n)]
                runs = ({"mj": mj_runs[key], "physics": physics_runs[key]}
                        | ({"hw": hw_runs[key]} if key in hw_runs else {}))
                rate = measure(runs, args.seconds, WARMUP, CHUNK, flip=bool((repeat + n // 20) % 2))
                out["mj"].append(rate["mj"])
                out["physics"].append(rate["physics"])
                out["share"].append(100.0 * rate["mj"] / rate["physics"])
                out["collisions"] += mj_runs[key].collisions
                out["mj_resets"] += mj_runs[key].resets
                if key in hw_runs:
                    out["hw"].append(rate["hw"])
                    out["crashes"] += hw_runs[key].crashes
                    out["hw_resets"] += hw_runs[key].resets
                hw_rate = rate["hw"] if key in hw_runs else case.reference.get(n, float("nan"))
                out["ratio"].append(rate["mj"] / hw_rate)
    wall = time.perf_counter() - wall

    hw_label = f"highway-env {hw_version}" if gymnasium else "highway-env (not run)"
    print(f"straight 3-lane highway, ego + N vehicles, {args.seconds:g} simulated s per case, "
          f"{args.repeats} repeat(s){' (medians)' if args.repeats > 1 else ''}, "
          f"CPU time (time.process_time)")
    print(f"{hw_label}: env.step(IDLE), policy_frequency 1 Hz, render_mode=None; "
          f"mjdrive: World + RouteFollower, MuJoCo at 0.005 s")
    print("mjdrive control_period 0.065 s for highway-v0's 15 Hz: 13 physics steps of 0.005 s = 15.4 Hz, "
          "the nearest multiple of the physics step")
    print(f"{'config':<16} {'Hz':>7} {'N':>3} {'mjdrive sim s/s':>16} {'physics-only':>12} {'%':>4} "
          f"{'highway-env sim s/s':>20} {'ratio':>6} {'issue hw ref':>12} {'mj collisions':>13} "
          f"{'hw crashes':>10}")
    for case in CASES:
        hz = f"{1.0 / case.control_period:.1f}/{case.simulation_frequency}"
        for n in counts:
            out = results[(case.env_id, n)]
            hw = f"{median(out['hw']):.1f}" if out["hw"] else "-"
            ref = f"{case.reference[n]:.1f}" if n in case.reference else "-"
            crashes = str(out["crashes"]) if out["hw"] else "-"
            print(f"{case.env_id:<16} {hz:>7} {n:>3} {median(out['mj']):>16.1f} {median(out['physics']):>12.1f} "
                  f"{median(out['share']):>4.0f} {hw:>20} {median(out['ratio']):>6.1f} {ref:>12} "
                  f"{out['collisions']:>13} {crashes:>10}")
    print("physics-only: sim s/s of the same model with mj_step only (fixed ego controls, stand-in traffic "
          "update); %: mjdrive / physics-only, measured in the same run.")
    print("Hz: mjdrive traffic / highway-env simulation frequency. ratio: mjdrive / highway-env"
          + (" (same run)" if gymnasium else " (issue's reference numbers, NOT the same run)")
          + ". issue hw ref: highway-env 1.12.1 measured on this machine with the CPU to itself.")
    print("hw crashes: highway-env episodes ended by an ego crash (the IDLE ego holds its speed and does not "
          "brake for slower cars), each followed by a timed reset; mj collisions: impacts of mjdrive's ego.")

    largest = 80 if 80 in counts else counts[-1]
    note = "" if largest == 80 else " (the target is stated at 80 vehicles)"
    loop = results[(CASES[0].env_id, largest)]
    rate, share = median(loop["mj"]), median(loop["share"])
    print(f"target: mjdrive >= {LOOP_TARGET:g} simulated s/s ({CASES[0].env_id}) at {largest} vehicles: "
          f"{rate:.1f} -> {'met' if rate >= LOOP_TARGET else 'NOT met'}{note}")
    print(f"target: mjdrive >= {SHARE_TARGET:g} % of the physics-only limit ({CASES[0].env_id}) at {largest} "
          f"vehicles: {share:.0f} % -> {'met' if share >= SHARE_TARGET else 'NOT met'}{note}")
    for case in CASES:
        ratio = median(results[(case.env_id, largest)]["ratio"])
        verdict = "met" if ratio >= case.target else "NOT met"
        print(f"target: mjdrive >= {case.target:g}x {case.env_id} at {largest} vehicles: "
              f"{ratio:.1f}x -> {verdict}{note}")
    if len(counts) >= 2:
        for case in CASES:
            mj = [median(results[(case.env_id, n)]["mj"]) for n in counts]
            k = growth_exponent(counts, mj)
            a, b = linear_fit(counts, mj)
            line = (f"target: mjdrive cost about linear in N ({case.env_id}): CPU ms per simulated s = "
                    f"{a:.1f} {'+' if b >= 0 else '-'} {abs(b):.3f} N (least squares), "
                    f"growth exponent {k:.2f} (1 = linear; passes at <= 1.1)")
            if gymnasium:
                hw = [median(results[(case.env_id, n)]["hw"]) for n in counts]
                line += f", highway-env {growth_exponent(counts, hw):.2f}"
            print(line + f" -> {'met' if k <= 1.1 else 'NOT met'}")
    collisions = sum(out["collisions"] for out in results.values())
    resets = sum(out["mj_resets"] for out in results.values())
    print(f"mjdrive collisions: {collisions} (expected 0); mjdrive resets near the road's end: {resets}")
    print(f"wall time {wall:.0f} s. Rerun: python scripts/bench_traffic.py --seconds {args.seconds:g} "
          f"--counts {' '.join(map(str, counts))} --repeats {args.repeats}"
          + ("" if gymnasium else f"   (install highway-env first: {INSTALL})"))


if __name__ == "__main__":
    main()
