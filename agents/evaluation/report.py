"""Tables and figures from evaluation and training records: the one table printer (every
task's columns are keys of :data:`COLUMNS`), seed 000's Figs. 4a, 5a and 7-14, and the
highway and training curves.

Tables are printed as Markdown; figures are PNG files written atomically.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from agents.evaluation.episodes import Episode, Summary
from agents.evaluation.figures import figure as _figure
from agents.evaluation.figures import save as _save


def _percent(value: float) -> str:
    return f"{100 * value:.0f} %"


def _number(digits: int):
    return lambda value: "-" if np.isnan(value) else f"{value:.{digits}f}"


# Every column a table can show: a Summary field -> (header, how its value is written).
COLUMNS = {
    "runs": ("episodes", str),
    "success": ("success", _percent),
    "collisions": ("collisions", _percent),
    "departures": ("departures", _percent),
    "mean_return": ("mean return", _number(2)),
    "return_spread": ("return", None),  # mean ± std, from two fields
    "length_spread": ("length (steps)", None),
    "mean_abs_d": ("mean abs d (m)", _number(3)),
    "mean_abs_phi": ("mean abs phi (deg)", lambda v: "-" if np.isnan(v) else f"{np.degrees(v):.2f}"),
    "mean_duration": ("mean duration (s)", _number(1)),
    "interventions": ("interventions per episode", _number(1)),
    "slowed": ("slower (too close ahead) per episode", _number(1)),
    "kept_lane": ("kept lane (unsafe change) per episode", _number(1)),
    "median_final_gap": ("median final gap (m)", _number(2)),
    "median_stop_gap": ("median gap at standstill (m)", _number(2)),
    "median_ttc_at_onset": ("median TTC at brake onset (s)", _number(2)),
    "median_peak_decel": ("median peak decel (m/s^2)", _number(2)),
    "max_peak_decel": ("max peak decel (m/s^2)", _number(2)),
    "median_peak_jerk": ("median peak jerk (m/s^3)", _number(1)),
}


# 95 % intervals, printed after the other columns where the table shows the measure they bound.
INTERVALS = {"success": ("success 95 % CI", "success_ci", lambda low, high: f"{100 * low:.0f}-{100 * high:.0f} %"),
             "mean_return": ("mean return 95 % CI", "return_ci", lambda low, high: f"{low:.1f} to {high:.1f}"),
             "return_spread": ("mean return 95 % CI", "return_ci", lambda low, high: f"{low:.1f} to {high:.1f}")}


def _interval(summary: Summary, column: str) -> str:
    _, field, write = INTERVALS[column]
    low, high = getattr(summary, field)
    return "-" if np.isnan(low) else write(low, high)


def cell(summary: Summary, column: str) -> str:
    """The text of ``column`` (a key of COLUMNS) for ``summary``."""
    if column == "return_spread":
        return f"{summary.mean_return:.1f} ± {summary.std_return:.1f}"
    if column == "length_spread":
        return f"{summary.mean_length:.0f} ± {summary.std_length:.0f}"
    return COLUMNS[column][1](getattr(summary, column))


def table(rows: list[tuple[str, Summary]], columns: tuple[str, ...], first: str = "policy",
          extra: dict[str, dict[str, str]] | None = None) -> str:
    """One Markdown table of ``rows`` (label, summary) in ``columns`` (keys of COLUMNS); ``extra``
    maps a label to further cells under headers of its own (e.g. the paper's figures). The 95 %
    intervals of the success rate and the mean return close the table where it shows them."""
    extra = extra or {}
    extra_headers = list(dict.fromkeys(h for cells in extra.values() for h in cells))
    bounded = list(dict.fromkeys(c for c in columns if c in INTERVALS and
                                 (c != "return_spread" or "mean_return" not in columns)))
    headers = [first, *(COLUMNS[c][0] for c in columns), *extra_headers, *(INTERVALS[c][0] for c in bounded)]
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    for label, summary in rows:
        cells = [label, *(cell(summary, c) for c in columns),
                 *(extra.get(label, {}).get(h, "-") for h in extra_headers),
                 *(_interval(summary, c) for c in bounded)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def mean_and_spread(values, unit: str = "", digits: int = 1) -> str:
    """``mean ± sample standard deviation`` of ``values`` (one per training seed; 0 for one seed),
    with ``digits`` decimals and ``unit`` after: how the scripts' tables report spread over seeds."""
    values = np.asarray(values, dtype=float)
    spread = values.std(ddof=1) if len(values) > 1 else 0.0
    return f"{values.mean():.{digits}f} ± {spread:.{digits}f}{unit}"


def runs_name(configs: list[str], algos: list[str]) -> str:
    """A figure's name for the runs of ``configs`` x ``algos``: the configurations, and the algorithms
    where not both DQN and Double DQN were asked for (``"masks64"``, ``"masks64_ddqn"``)."""
    return "_".join(configs) + ("" if sorted(algos) == ["ddqn", "dqn"] else "_" + "_".join(algos))


def plot_trajectory(path: Path, route, episodes: list[Episode], title: str) -> None:
    """Actual (x, y) of each run against the route's centre line (seed 000 Figs. 7-9)."""
    plt, fig = _figure(5.5, 5.5)
    ax = fig.add_subplot(1, 1, 1)
    s = np.linspace(0.0, route.length, 600)
    desired = route.path.position(s)
    ax.plot(desired[:, 0], desired[:, 1], color="black", lw=3, alpha=0.35, label="desired")
    for k, e in enumerate(episodes):
        ax.plot(e.trace["x"], e.trace["y"], lw=0.8, color="tab:blue", label="actual" if k == 0 else None)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title)
    ax.legend(loc="best")
    _save(plt, fig, path)


def plot_d_phi(path: Path, episodes: list[Episode], period: float, title: str) -> None:
    """d(t) and phi(t) of each run (seed 000 Figs. 10-14)."""
    plt, fig = _figure(6.4, 5.0)
    ax_d, ax_phi = fig.add_subplot(2, 1, 1), fig.add_subplot(2, 1, 2)
    for e in episodes:
        t = period * np.arange(1, e.length + 1)
        ax_d.plot(t, e.trace["d"], lw=0.6, color="tab:blue", alpha=0.6)
        ax_phi.plot(t, np.degrees(e.trace["phi"]), lw=0.6, color="tab:red", alpha=0.6)
    ax_d.set_ylabel("d (m)")
    ax_phi.set_ylabel("phi (deg)")
    ax_phi.set_xlabel("t (s)")
    ax_d.set_title(title)
    for ax in (ax_d, ax_phi):
        ax.axhline(0.0, color="black", lw=0.5)
        ax.grid(alpha=0.3)
    _save(plt, fig, path)


def read_csv(path: Path) -> list[dict[str, float]]:
    with open(path, newline="") as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def plot_training(path: Path, runs: dict[str, Path], title: str) -> None:
    """Episode return against episodes for each run's ``train.csv`` (seed 000 Figs. 4a, 5a)."""
    plt, fig = _figure()
    ax = fig.add_subplot(1, 1, 1)
    for label, csv_path in runs.items():
        rows = read_csv(csv_path)
        if not rows:
            continue
        ax.plot([r["episodes"] for r in rows], [r["mean_return_20"] for r in rows], lw=1.0, label=label)
    ax.set_yscale("symlog", linthresh=100.0)  # early returns reach -10^4; late ones sit near +10^2
    ax.set_xlabel("episodes")
    ax.set_ylabel("episode return (mean of the last 20)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=7)
    _save(plt, fig, path)


def plot_collision_rate(path: Path, runs: dict[str, Path], title: str) -> None:
    """Collision rate over training (the last 20 episodes' share ending in a collision) per run."""
    plt, fig = _figure()
    ax = fig.add_subplot(1, 1, 1)
    for label, csv_path in runs.items():
        rows = [r for r in read_csv(csv_path) if "collision_rate_20" in r]
        ax.plot([r["frames"] for r in rows], [100 * r["collision_rate_20"] for r in rows], lw=1.0, label=label)
    _percent_axes(ax, "frames (decisions)", "episodes ending in a collision (%, last 20)", title)
    _save(plt, fig, path)


def plot_seed_spread(path: Path, groups: dict[str, list[Path]], title: str) -> None:
    """Learning curves over training seeds: for each group (an algorithm, its runs' directories), the
    mean and the min-max range over its runs of the episode return (``train.csv``'s mean of the last
    20 episodes, on a common frame grid) and of the in-training evaluations' success (``eval.csv``)."""
    plt, fig = _figure(6.4, 6.0)
    ax_return, ax_success = fig.add_subplot(2, 1, 1), fig.add_subplot(2, 1, 2)
    for (label, runs), color in zip(groups.items(), ("tab:blue", "tab:orange", "tab:green", "tab:red")):
        for ax, name, column, scale in ((ax_return, "train.csv", "mean_return_20", 1.0),
                                        (ax_success, "eval.csv", "success", 100.0)):
            curves = [read_csv(run / name) for run in runs]
            end = min(curve[-1]["frames"] for curve in curves)
            frames = np.linspace(0.0, end, 200) if name == "train.csv" else np.array(
                [r["frames"] for r in curves[0] if r["frames"] <= end])
            values = np.array([np.interp(frames, [r["frames"] for r in c], [scale * r[column] for r in c])
                               for c in curves])
            ax.plot(frames, values.mean(axis=0), color=color, lw=1.4, marker="o" if name == "eval.csv" else None,
                    label=f"{label}: mean of {len(runs)} seeds")
            ax.fill_between(frames, values.min(axis=0), values.max(axis=0), color=color, alpha=0.2)
    ax_return.set_ylabel("episode return (mean of the last 20)")
    ax_return.set_title(title)
    ax_success.set_xlabel("frames (decisions)")
    ax_success.set_ylabel("in-training evaluation: success (%)")
    ax_success.set_ylim(-5, 105)
    for ax in (ax_return, ax_success):
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=7)
    _save(plt, fig, path)


def plot_density(path: Path, success: dict[str, dict[int, float]], paper: dict[int, float], title: str) -> None:
    """Success rate (%) against traffic count for each policy, with the paper's."""
    plt, fig = _figure()
    ax = fig.add_subplot(1, 1, 1)
    for label, by_count in [("seed 002 (paper)", paper), *success.items()]:
        counts = sorted(by_count)
        ax.plot(counts, [100 * by_count[n] for n in counts], marker="o", lw=1.2, label=label,
                ls="--" if label.startswith("seed 002") else "-")
    _percent_axes(ax, "vehicles", "success: 40 s without a crash (%)", title)
    _save(plt, fig, path)


def _percent_axes(ax, xlabel: str, ylabel: str, title: str) -> None:
    """Labels, a 0-100 % range, a light grid and the legend."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_ylim(0, 100)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=7)
