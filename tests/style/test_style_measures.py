"""Style measures recover each component of a teacher's style, with numbers."""

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mindmeld_lfd.errors import DatasetError
from mindmeld_lfd.style.measures import StyleMeasureConfig, TaskStyle, measure_task, measure_task_multi
from mindmeld_lfd.style.participants import aggregate_tasks, measure_dataset, weighted_median
from mindmeld_lfd.tasks.dataset import from_frame

DT = 0.1


def smooth_turns(rng, steps=180, amplitude=600.0):
    """Optimal-label-like series: held turns and straight stretches, smoothed, clipped at the lock."""
    target, k = np.zeros(steps), 0
    while k < steps:
        length = int(rng.integers(8, 40))
        target[k : k + length] = 0.0 if rng.random() < 0.35 else rng.uniform(-amplitude, amplitude)
        k += length
    kernel = np.exp(-0.5 * (np.arange(-8, 9) / 3.0) ** 2)
    kernel /= kernel.sum()
    return np.clip(np.convolve(np.pad(target, 8, mode="edge"), kernel, "valid"), -540, 540)


def shifted(series, shift_s, gain=1.0):
    index = np.arange(series.shape[0], dtype=float)
    return np.clip(gain * np.interp(index - shift_s / DT, index, series), -540, 540)


@pytest.fixture(scope="module")
def rollouts():
    rng = np.random.default_rng(3)
    return [smooth_turns(rng, int(rng.integers(120, 200))) for _ in range(12)]


@pytest.mark.parametrize("gain", [0.5, 0.8, 1.3, 2.0, 2.6])
def test_pure_gain_is_measured_within_five_percent(rollouts, gain):
    tasks = [measure_task(shifted(o, 0.0, gain), o, DT) for o in rollouts]
    style = aggregate_tasks("p", tasks)
    assert np.exp(style.over_under) == pytest.approx(gain, rel=0.05)
    assert abs(style.delay) < 0.05
    # Every single rollout too, even those where most of an over-corrector's wheel is at the lock.
    assert np.allclose(np.exp([t.over_under for t in tasks]), gain, rtol=0.05)


@pytest.mark.parametrize("delay", [0.3, 0.7])
def test_pure_delay_is_measured_within_one_step(rollouts, delay):
    style = aggregate_tasks("p", [measure_task(shifted(o, delay), o, DT) for o in rollouts])
    assert style.delay == pytest.approx(delay, abs=DT)
    assert abs(style.over_under) < 0.05


@pytest.mark.parametrize("delay", [-0.2, -0.5])
def test_anticipation_is_measured_negative(rollouts, delay):
    style = aggregate_tasks("p", [measure_task(shifted(o, delay), o, DT) for o in rollouts])
    assert style.delay < 0
    assert style.delay == pytest.approx(delay, abs=DT)


def test_gain_and_delay_together_do_not_leak_into_each_other(rollouts):
    style = aggregate_tasks("p", [measure_task(shifted(o, 0.5, 1.8), o, DT) for o in rollouts])
    assert np.exp(style.over_under) == pytest.approx(1.8, rel=0.05)
    assert style.delay == pytest.approx(0.5, abs=DT)


def test_robust_to_noise_and_dead_band(rollouts):
    """A noisy teacher with a dead-band around zero: gain within 10 %, delay within 1.5 steps."""
    rng = np.random.default_rng(0)
    tasks = []
    for o in rollouts:
        wanted = shifted(o, 0.4, 1.5)
        wanted = np.where(np.abs(wanted) < 15, 0.0, wanted)
        tasks.append(measure_task(np.clip(wanted + rng.normal(0, 15, wanted.shape), -540, 540), o, DT))
    style = aggregate_tasks("p", tasks)
    assert np.exp(style.over_under) == pytest.approx(1.5, rel=0.10)
    assert style.delay == pytest.approx(0.4, abs=0.15)


def test_flat_rollout_is_uninformative_and_ignored_by_the_aggregate(rollouts):
    flat = measure_task(np.zeros(100), np.zeros(100), DT)
    assert flat.gain_weight == 0 and not flat.informative
    good = [measure_task(shifted(o, 0.3, 1.2), o, DT) for o in rollouts[:3]]
    style = aggregate_tasks("p", good + [flat])
    assert np.exp(style.over_under) == pytest.approx(1.2, rel=0.05)
    assert style.tasks == 3


def test_weighted_median():
    assert weighted_median([1.0, 2.0, 10.0], [1.0, 1.0, 1.0]) == 2.0
    assert weighted_median([1.0, 2.0, 10.0], [1.0, 1.0, 5.0]) == 10.0
    assert weighted_median([1.0, 2.0], [1.0, 1.0]) == 1.5
    assert np.isnan(weighted_median([np.nan], [1.0]))


def test_multi_dimensional_labels_average_the_dimensions(rollouts):
    n = min(len(rollouts[0]), len(rollouts[1]))
    o = np.stack([rollouts[0][:n], rollouts[1][:n]], axis=1)
    # each dimension has its own style: over-correcting and late, under-correcting and early
    a = np.stack([shifted(o[:, 0], 0.3, 1.5), shifted(o[:, 1], -0.2, 0.7)], axis=1)
    parts = [measure_task(a[:, d], o[:, d], DT) for d in range(2)]
    assert np.exp(parts[0].over_under) == pytest.approx(1.5, rel=0.05)
    assert parts[0].delay == pytest.approx(0.3, abs=DT)
    assert np.exp(parts[1].over_under) == pytest.approx(0.7, rel=0.05)
    assert parts[1].delay == pytest.approx(-0.2, abs=DT)
    style = measure_task_multi(a, o, DT)
    assert isinstance(style, TaskStyle)
    gw = np.array([p.gain_weight for p in parts])
    tw = np.array([p.delay_weight for p in parts])
    assert style.over_under == pytest.approx(np.dot(gw, [p.over_under for p in parts]) / gw.sum(), rel=1e-12)
    assert style.delay == pytest.approx(np.dot(tw, [p.delay for p in parts]) / tw.sum(), rel=1e-12)
    # both dimensions count: the result lies well inside the two styles, not at either one
    assert np.log(0.7) + 0.1 < style.over_under < np.log(1.5) - 0.1
    assert -0.2 + DT < style.delay < 0.3 - DT


def _frame(rollouts, styles):
    rows = []
    for p, (gain, delay) in enumerate(styles):
        for k, o in enumerate(rollouts):
            a = shifted(o, delay, gain)
            rows.append(
                pd.DataFrame(
                    {
                        "participant": f"p{p}",
                        "task": f"t{k}",
                        "step": np.arange(len(o)),
                        "time": np.arange(len(o)) * DT,
                        "label_0": a,
                        "truth_0": o,
                    }
                )
            )
    return pd.concat(rows, ignore_index=True)


def test_measure_dataset_ranks_people(rollouts):
    styles = [(0.6, 0.5), (1.0, 0.0), (1.7, -0.3)]
    measured = measure_dataset(from_frame(_frame(rollouts[:4], styles)))
    assert measured["participant"].tolist() == ["p0", "p1", "p2"]
    assert np.allclose(np.exp(measured["over_under"]), [0.6, 1.0, 1.7], rtol=0.05)
    assert np.allclose(measured["delay"], [0.5, 0.0, -0.3], atol=DT)


def test_measure_dataset_without_truth_is_a_dataset_error(rollouts):
    frame = _frame(rollouts[:1], [(1.0, 0.0)]).drop(columns=["truth_0"])
    with pytest.raises(DatasetError, match="truth"):
        measure_dataset(from_frame(frame))


def test_config_rejects_bad_values():
    from mindmeld_lfd.errors import ConfigError

    with pytest.raises(ConfigError, match="window_s"):
        StyleMeasureConfig(window_s=0)
    with pytest.raises(ConfigError, match="gain_range"):
        StyleMeasureConfig(gain_range=(2.0, 3.0))


def test_measures_do_not_depend_on_the_unit_of_the_labels():
    """The same teacher in wheel degrees and in radians of front-wheel angle measures the same style."""
    t = np.arange(150) * 0.1
    optimal = 200.0 * np.sin(t / 1.5) * np.exp(-(((t - 7) / 5) ** 2))
    shift = 3
    person = 1.4 * np.concatenate([np.full(shift, optimal[0]), optimal[:-shift]])
    frame = pd.DataFrame(
        {"participant": "a", "task": "t1", "step": np.arange(150), "time": t, "label_0": person, "truth_0": optimal}
    )
    config = StyleMeasureConfig(label_limit=None)
    in_degrees = measure_dataset(from_frame(frame), config)
    radians = frame.assign(label_0=np.radians(person / 15.0), truth_0=np.radians(optimal / 15.0))
    in_radians = measure_dataset(from_frame(radians), config)
    assert in_degrees["over_under"].iloc[0] == pytest.approx(np.log(1.4), abs=0.05 * np.log(1.4))
    assert in_radians["over_under"].iloc[0] == pytest.approx(in_degrees["over_under"].iloc[0], abs=1e-6)
    assert in_radians["delay"].iloc[0] == pytest.approx(in_degrees["delay"].iloc[0], abs=1e-9)
    assert in_degrees["delay"].iloc[0] == pytest.approx(0.3, abs=0.1)


@settings(max_examples=200, deadline=None)
@given(
    values=st.lists(st.floats(-100, 100, allow_nan=False), min_size=1, max_size=12),
    data=st.data(),
)
def test_weighted_median_is_numpys_inverted_cdf_quantile_except_on_a_tie(values, data):
    weights = data.draw(st.lists(st.floats(0.01, 10.0), min_size=len(values), max_size=len(values)))
    values, weights = np.array(values), np.array(weights)
    ours = weighted_median(values, weights)
    cumulative = np.cumsum(weights[np.argsort(values, kind="stable")])
    if not np.isclose(cumulative, cumulative[-1] / 2).any():  # no exact tie at half
        assert ours == np.quantile(values, 0.5, weights=weights, method="inverted_cdf")
    # equal weights: numpy's median (midpoint of the middle two); numpy's weighted quantile takes the lower one
    assert weighted_median(values, np.ones(len(values))) == pytest.approx(np.median(values), abs=1e-12)
    assert weighted_median(-values, weights) == pytest.approx(-ours, abs=1e-12)


def test_the_own_golden_section_search_needs_fewer_warps_than_scipys_for_the_same_minimum():
    from scipy.optimize import minimize_scalar

    from mindmeld_lfd.style.dtw import warping_cost
    from mindmeld_lfd.style.measures import _golden_minimum

    rng = np.random.default_rng(0)
    ours_calls = scipy_calls = 0
    for _ in range(6):
        o = smooth_turns(rng)
        a = shifted(o, rng.uniform(-0.5, 0.5), np.exp(rng.uniform(-1, 1))) + rng.normal(0, 10, len(o))
        scale = np.sqrt(np.mean(o**2))
        calls = [0]

        def cost(log_gain, o=o, a=a, scale=scale, calls=calls):
            calls[0] += 1
            return warping_cost(a / scale, np.clip(np.exp(log_gain) * o, -540, 540) / scale, 10)

        low, high = np.log(0.3), np.log(3.0)
        calls[0] = 0
        ours = _golden_minimum(cost, low, high, 14)
        ours_calls += calls[0]
        calls[0] = 0
        theirs = minimize_scalar(cost, bracket=(low, high), method="golden", options={"xtol": 1e-4}).x
        scipy_calls += calls[0]
        assert ours == pytest.approx(theirs, abs=2e-3)
    assert ours_calls == 6 * 16 and scipy_calls > 1.3 * ours_calls


def test_a_rollout_the_measure_refuses_is_named_by_file_participant_and_task(rollouts):
    from mindmeld_lfd.tasks.dataset import CalibrationDataset

    frame = _frame(rollouts[:1], [(1.0, 0.0)])
    frame["time"] = 0.0  # past the reader's checks, as a frame built in code could be
    dataset = CalibrationDataset(frame, 1, "made.csv")
    with pytest.raises(DatasetError, match=r"made.csv: participant 'p0', task 't0': dt must be > 0"):
        measure_dataset(dataset)


@pytest.mark.parametrize("value", ["nan", "-1"])
def test_a_label_limit_that_is_no_number_is_named_as_the_option(value, tmp_path, capsys):
    """NaN slipped past the >= 0 check and came back as StyleMeasureConfig's field name."""
    from mindmeld_lfd.cli import main

    data = tmp_path / "labels.csv"
    data.write_text("participant,task,t,label_0,optimal_0\np1,a,0,1.0,1.0\n")
    assert main(["style", "measure", str(data), "--label-limit", value]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--label-limit must be >= 0" in err and "StyleMeasureConfig" not in err
