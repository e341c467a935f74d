"""Braking metrics: final gap, TTC at brake onset, peak deceleration and jerk, their summary and plot."""

import math

import numpy as np
import pytest

from agents.evaluation.braking import BrakingMetrics, BrakingTrace, braking_metrics, plot_braking, summarise_braking

PERIOD = 0.2  # s, seed 000's braking task


def constant_deceleration_stop(start_speed=10.0, decel=5.0, start_gap=30.0, driving_samples=2):
    """Two samples at ``start_speed``, then a stop at ``decel`` m/s^2; gaps from the trapezoid rule."""
    braking_samples = int(round(start_speed / (decel * PERIOD)))
    speed = np.concatenate([np.full(driving_samples, start_speed),
                            start_speed - decel * PERIOD * np.arange(1, braking_samples + 1)])
    travelled = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * PERIOD)])
    gap = start_gap - travelled
    braking = np.arange(speed.size) >= driving_samples
    return speed, gap, braking


def test_constant_deceleration_stop():
    speed, gap, braking = constant_deceleration_stop()
    assert speed[-1] == pytest.approx(0.0, abs=1e-12)

    m = braking_metrics(speed, gap, braking, PERIOD)

    assert m.peak_decel == pytest.approx(5.0, abs=1e-6)
    assert m.ttc_at_onset == pytest.approx(gap[2] / speed[2])
    assert speed[2] == pytest.approx(9.0)  # the onset is the first braking sample, not a driving one
    assert m.final_gap == gap[-1]
    assert m.peak_jerk == pytest.approx(5.0 / PERIOD)  # 0 -> 5 m/s^2 over one sample: 25 m/s^3


def test_braking_from_the_first_sample_uses_that_sample():
    speed, gap, braking = constant_deceleration_stop(driving_samples=0)
    m = braking_metrics(speed, gap, braking, PERIOD)
    assert m.ttc_at_onset == pytest.approx(gap[0] / speed[0])


def test_never_braking_at_constant_speed():
    speed = np.full(6, 8.0)
    gap = 40.0 + 1.0 * PERIOD * np.arange(6)  # a lead car pulling away: the last gap is the largest
    m = braking_metrics(speed, gap, np.zeros(6, bool), PERIOD)
    assert math.isnan(m.ttc_at_onset)
    assert m.peak_decel == 0.0
    assert m.peak_jerk == 0.0
    assert m.final_gap == pytest.approx(gap[-1])


def test_speeding_up_is_no_deceleration():
    speed = np.array([1.0, 2.0, 4.0])
    m = braking_metrics(speed, np.array([20.0, 19.0, 18.0]), np.zeros(3, bool), PERIOD)
    assert m.peak_decel == 0.0
    assert m.peak_jerk == pytest.approx((10.0 - 5.0) / PERIOD)


def test_brake_onset_at_standstill_does_not_count():
    speed = np.array([0.0, 0.0, 0.05, 0.0])
    braking = np.array([False, True, True, True])
    m = braking_metrics(speed, np.full(4, 3.0), braking, PERIOD)
    assert math.isnan(m.ttc_at_onset)
    # Rolling while the brake stays on from a standstill onset is no new onset either.
    rolling = braking_metrics([0.0, 0.5, 0.3], [3.0, 2.9, 2.8], [True, True, True], PERIOD)
    assert math.isnan(rolling.ttc_at_onset)


def test_first_moving_onset_counts_after_one_at_standstill():
    speed = np.array([0.0, 0.0, 2.0, 4.0, 3.0])
    gap = np.array([10.0, 10.0, 9.0, 8.0, 7.0])
    braking = np.array([True, False, False, False, True])
    m = braking_metrics(speed, gap, braking, PERIOD)
    assert m.ttc_at_onset == pytest.approx(7.0 / 3.0)


def test_jerk_needs_three_samples():
    m = braking_metrics([5.0, 4.0], [10.0, 9.0], [True, True], PERIOD)
    assert math.isnan(m.peak_jerk)
    assert m.peak_decel == pytest.approx(5.0)
    one = braking_metrics([5.0], [10.0], [False], PERIOD)
    assert one.peak_decel == 0.0 and one.final_gap == 10.0


@pytest.mark.parametrize("speed, gap, braking, period, named", [
    ([1.0, 2.0], [1.0], [False, False], PERIOD, "gap"),
    ([1.0, 2.0], [1.0, 2.0], [False], PERIOD, "braking"),
    ([1.0, 2.0], [1.0, 2.0], [False, False], 0.0, "period"),
    ([1.0, 2.0], [1.0, 2.0], [False, False], -0.2, "period"),
    ([], [], [], PERIOD, "speed"),
    ([[1.0, 2.0]], [[1.0, 2.0]], [[False, False]], PERIOD, "speed"),
])
def test_bad_input_names_the_argument(speed, gap, braking, period, named):
    with pytest.raises(ValueError, match=named):
        braking_metrics(speed, gap, braking, period)


def test_summary_over_episodes():
    metrics = [BrakingMetrics(final_gap=1.0, ttc_at_onset=2.0, peak_decel=3.0, peak_jerk=10.0),
               BrakingMetrics(final_gap=2.0, ttc_at_onset=float("nan"), peak_decel=6.0, peak_jerk=float("nan")),
               BrakingMetrics(final_gap=4.0, ttc_at_onset=4.0, peak_decel=4.0, peak_jerk=30.0)]
    s = summarise_braking(metrics)
    assert s["median_final_gap_m"] == 2.0
    assert s["median_ttc_at_onset_s"] == 3.0  # over the finite TTCs only
    assert s["max_peak_decel_m_s2"] == 6.0
    assert s["median_peak_decel_m_s2"] == 4.0
    assert s["median_peak_jerk_m_s3"] == 20.0


def test_summary_without_a_finite_ttc_is_nan():
    s = summarise_braking([BrakingMetrics(1.0, float("nan"), 0.0, 0.0)])
    assert math.isnan(s["median_ttc_at_onset_s"])
    assert s["median_final_gap_m"] == 1.0


def test_plot_writes_a_png_atomically(tmp_path):
    path = tmp_path / "figures" / "braking.png"  # the parent does not exist yet
    stop = BrakingTrace(*constant_deceleration_stop())
    cruise = (np.full(5, 8.0), np.linspace(40.0, 32.0, 5), np.zeros(5, bool))  # a plain triple, no onset
    plot_braking(path, [stop, cruise], PERIOD, "braking test")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in path.parent.iterdir()] == ["braking.png"]


def test_tables_close_with_95_percent_intervals_of_success_and_mean_return():
    from agents.evaluation.episodes import Episode, mean_interval, summarise, wilson_interval
    from agents.evaluation.report import table
    from mjdrive.tasks.base import COLLISION, STOPPED

    assert wilson_interval(20, 20) == pytest.approx((0.8389, 1.0), abs=1e-4)   # never a point at 100 %
    assert wilson_interval(0, 20) == pytest.approx((0.0, 0.1611), abs=1e-4)
    low, high = wilson_interval(59, 60)
    assert low < 59 / 60 < high
    returns = np.array([10.0, 12.0, 9.0, 30.0, 11.0, 10.5, 9.5, 12.5])
    low, high = mean_interval(returns)
    assert low < returns.mean() < high < returns.max()
    assert mean_interval(returns) == (low, high)                                  # the same table twice
    episodes = [Episode(k, r, 10, STOPPED if k < 6 else COLLISION, {}) for k, r in enumerate(returns)]
    summary = summarise(episodes, STOPPED)
    assert summary.success_ci == wilson_interval(6, 8)
    header, _, row = table([("policy", summary)], ("runs", "success", "mean_return")).splitlines()
    assert header.endswith("| success 95 % CI | mean return 95 % CI |")
    assert row.endswith(f"| {100 * summary.success_ci[0]:.0f}-{100 * summary.success_ci[1]:.0f} % "
                        f"| {low:.1f} to {high:.1f} |")
