"""Over/under-correction and delay/anticipation of a teacher, measured by DTW against the optimal labels.

MIND MELD (Sec. V-D, "stylistic tendencies") and Reciprocal MIND MELD (Sec. III-A)
measure how a person departs from optimal along two dimensions by dynamic time
warping between the person's labels ``a`` and the optimal labels ``o`` of a
calibration rollout. This module makes those two numbers precise.

Model behind the measures
-------------------------
A teacher whose labels are ``a_t ~= g * o(t - tau)`` has gain ``g`` (over-
correcting when ``g > 1``) and time shift ``tau`` (delayed when ``tau > 0``). The
measures estimate ``log g`` and ``tau`` without assuming anything else about how
the teacher produces labels.

Per rollout (:func:`measure_task`), with ``T`` steps of length ``dt``:

1. **Warp on shape, not amplitude.** DTW pairs samples of similar *value*; had
   we warped the raw series, an over-corrector's large values would be paired
   with whatever optimal values are closest in size, and amplitude would leak
   into timing (and back into the gain). So the person's labels ``a`` are
   warped against the labels a teacher of gain ``g`` would give,
   ``e_g = sat(g * o)`` (``sat`` clips at the wheel's lock, ``label_limit``, as
   the person's own wheel is clipped), both divided by ``rms(o)``. The gain of
   the warp is the one that makes the two most alike:
   ``g_w = argmin_g DTW(a, e_g)`` (a log-spaced grid over ``gain_range``, then a
   golden-section search). A pure-gain teacher has ``DTW(a, e_g) = 0`` exactly at
   its gain and gives the diagonal path. Saturation matters in this domain: the
   optimal labels sit at the lock for long stretches, so an over-corrector's
   wheel is clipped much of the time and any fit that ignores this reads them
   as nearly neutral.
2. **Exact DTW** (:func:`mindmeld_lfd.style.dtw.warping_path`) with a
   Sakoe-Chiba window of ``window_s`` seconds (default 2 s, wider than any
   human reaction shift, narrow enough to forbid absurd alignments).
3. **Trim the forced ends.** A DTW path must start at ``(0, 0)`` and end at
   ``(T-1, T-1)``; for a shifted teacher that forces a vertical or horizontal
   run along the first/last row or column that says nothing about the shift.
   Pairs with ``i`` or ``j`` on the first or last index are dropped.
4. **Delay** is the weighted mean index offset along the path times ``dt``:

       delay = dt * sum_k w_k (i_k - j_k) / sum_k w_k,
       w_k = |x'(i_k)| * |y'(j_k)|

   (``x = a / rms(o)``, ``y = e_{g_w} / rms(o)`` the series of the final warp,
   ``'`` = central difference). Timing is identified only where the signals
   change: on a flat stretch any offset aligns equally well and DTW's choice is
   arbitrary, so it gets (almost) no weight. Using both slopes also discounts
   pairs where the person is flat while the optimal moves (a lapse, a dead-band)
   and the alignment is forced rather than informative. Positive = the person's
   sample ``i`` matches an *earlier* optimal sample ``j``, i.e. delayed.
5. **Over/under** is the log of the least-squares gain of the person's raw
   labels on the optimal labels over the aligned pairs ``k`` of the final warp:

       g_hat = sum_k a_{i_k} o_{j_k} / sum_k o_{j_k}^2,     over_under = log g_hat,

   over the pairs where neither ``|a_{i_k}|`` nor ``|g_w o_{j_k}|`` is within
   ``saturation_fraction`` of the limit (a clipped pair only says "at least
   this much"; it is a censored observation of the gain). The optimal label is
   the noise-free regressor, so ordinary least squares through the origin is
   the right estimator (zero, wheel straight, is physically meaningful); it
   weights pairs by ``o^2``, so flat stretches near zero (and a dead-band
   around them) barely count. If fewer than ``min_free_fraction`` of the pairs
   are free, ``log g_w`` (which the unclipped transitions determine) is used.
   ``log`` makes the measure symmetric: halving and doubling are equally far
   from 0.

Per person and per dataset (:mod:`mindmeld_lfd.style.participants`): the
weighted median over a person's rollouts of each measure.

For ``k > 1`` action dimensions each dimension is measured on its own and the
per-rollout measures are the weight-averaged dimensions.

When a measure cannot be taken
------------------------------
A teacher whose labels never move (the wheel left straight, all zeros) is measured
like any other: their gain is 0, floored at ``gain_range[0]`` like any gain <= 0,
so they read as extreme under-correction (``log 0.05``), the limit a person who
never corrects is. Their delay is NaN: labels that never change show no timing.
A measure is NaN, and says why, where a rollout carries no information: fewer
than 5 steps, optimal labels below ``min_signal`` (nothing to be over- or under-
corrected; both measures), or no aligned step where both series change (delay
only). :attr:`TaskStyle.note` and
:attr:`~mindmeld_lfd.style.participants.ParticipantStyle.note` give the reason, and
:func:`~mindmeld_lfd.style.participants.measure_dataset` collects the participants'
notes in ``attrs["notes"]`` (participant -> note).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.sim.car import WHEEL_LIMIT_DEG
from mindmeld_lfd.style.dtw import warping_cost, warping_path


@dataclass(frozen=True)
class StyleMeasureConfig:
    """Options of the DTW style measures (defaults are the package's measures)."""

    window_s: float | None = 2.0
    """Sakoe-Chiba window in seconds (None: unconstrained DTW)."""
    min_signal: float | None = None
    """Rollouts whose optimal labels have an rms below this (in the labels' unit) are skipped; None:
    ``min_signal_fraction`` of the median rms over the dataset's rollouts
    (:func:`~mindmeld_lfd.style.participants.measure_dataset`), or
    only flat rollouts for :func:`measure_task` alone."""
    min_signal_fraction: float = 0.025
    """The relative threshold used when ``min_signal`` is None (2.5 %: 5 degrees of a 200-degree rms)."""
    label_limit: float | None = WHEEL_LIMIT_DEG
    """Where labels saturate (the wheel's lock, degrees); None: they do not."""
    saturation_fraction: float = 0.98
    """Pairs within this fraction of the limit count as saturated and stay out of the gain fit."""
    min_free_fraction: float = 0.1
    """Below this fraction of unsaturated pairs the warp's gain is used instead of the fit."""
    gain_range: tuple[float, float] = (0.05, 20.0)
    """Gains searched for the warp."""
    gain_grid: int = 9
    """Coarse grid points over ``gain_range`` (log-spaced) before the golden-section search."""
    gain_iterations: int = 14
    """Golden-section iterations (the bracket shrinks by 0.618 each)."""

    def __post_init__(self) -> None:
        if self.window_s is not None and not self.window_s > 0:
            raise ConfigError(f"StyleMeasureConfig.window_s must be > 0 seconds or None, got {self.window_s!r}")
        if self.min_signal is not None and not self.min_signal >= 0:
            raise ConfigError(f"StyleMeasureConfig.min_signal must be >= 0 or None, got {self.min_signal!r}")
        if not 0 <= self.min_signal_fraction < 1:
            raise ConfigError(
                f"StyleMeasureConfig.min_signal_fraction must be in [0, 1), got {self.min_signal_fraction!r}"
            )
        if self.label_limit is not None and not self.label_limit > 0:
            raise ConfigError(f"StyleMeasureConfig.label_limit must be > 0 or None, got {self.label_limit!r}")
        if not 0 < self.saturation_fraction <= 1:
            raise ConfigError(
                f"StyleMeasureConfig.saturation_fraction must be in (0, 1], got {self.saturation_fraction!r}"
            )
        low, high = self.gain_range
        if not 0 < low < 1 < high:
            raise ConfigError(f"StyleMeasureConfig.gain_range must satisfy 0 < low < 1 < high, got {self.gain_range!r}")
        if self.gain_grid < 3 or self.gain_iterations < 1:
            raise ConfigError(
                f"StyleMeasureConfig needs gain_grid >= 3 and gain_iterations >= 1, got "
                f"{self.gain_grid!r}, {self.gain_iterations!r}"
            )


@dataclass(frozen=True)
class TaskStyle:
    """Style measured on one rollout: ``over_under = log g_hat``, ``delay`` in seconds, and their weights."""

    over_under: float
    delay: float
    gain_weight: float
    delay_weight: float
    pairs: int
    note: str = ""
    """Why ``over_under`` and/or ``delay`` is NaN (empty when both are measured)."""

    @property
    def informative(self) -> bool:
        return self.gain_weight > 0 and np.isfinite(self.over_under)


_MIN_STEPS = 5
_CONSTANT = "the labels never change, so they show no timing"
_NO_TIMING = "no aligned step where both the labels and the optimal labels change, so nothing shows the timing"


def _uninformative(note: str) -> TaskStyle:
    return TaskStyle(float("nan"), float("nan"), 0.0, 0.0, 0, note)


def rms(values: np.ndarray) -> float:
    """The root mean square of ``values``: a rollout's signal, which ``min_signal`` compares."""
    return float(np.sqrt(np.mean(values**2)))


def _saturate(values: np.ndarray, limit: float | None) -> np.ndarray:
    return values if limit is None else np.clip(values, -limit, limit)


def _inside(path, n: int):
    """Index pairs of a path without the forced runs along the first/last row and column (step 3)."""
    i, j = path.x_index, path.y_index
    keep = (i > 0) & (j > 0) & (i < n - 1) & (j < n - 1)
    return i[keep], j[keep]


def _golden_minimum(cost, low: float, high: float, iterations: int) -> float:
    """Golden-section search for the minimum of ``cost`` on ``[low, high]``: ``iterations + 2`` evaluations.

    Kept instead of ``scipy.optimize.minimize_scalar``: each evaluation is a DTW, and scipy's golden method
    needs more of them for the same minimum, while its bounded (Brent) method lands off the minimum on this
    non-smooth warp cost (docs/library_numerics.md; tests/style/test_style_measures.py checks both).
    """
    ratio = (np.sqrt(5.0) - 1.0) / 2.0
    a, b = low, high
    c, d = b - ratio * (b - a), a + ratio * (b - a)
    fc, fd = cost(c), cost(d)
    for _ in range(iterations):
        if fc <= fd:
            b, d, fd = d, c, fc
            c = b - ratio * (b - a)
            fc = cost(c)
        else:
            a, c, fc = c, d, fd
            d = a + ratio * (b - a)
            fd = cost(d)
    return 0.5 * (a + b)


def measure_task(labels, optimal_labels, dt: float, config: StyleMeasureConfig = StyleMeasureConfig()) -> TaskStyle:
    """Over/under and delay of one rollout (1-d series of equal length; see the module docstring)."""
    person = np.asarray(labels, dtype=float)
    optimal = np.asarray(optimal_labels, dtype=float)
    if person.ndim != 1 or person.shape != optimal.shape:
        raise ConfigError(
            f"labels and optimal labels must be 1-d series of the same length, got shapes "
            f"{person.shape} and {optimal.shape}"
        )
    if not dt > 0:
        raise ConfigError(f"dt must be > 0 seconds, got {dt!r}")
    if not (np.all(np.isfinite(person)) and np.all(np.isfinite(optimal))):
        raise ConfigError("labels and optimal labels must be finite (no NaN)")
    n = person.shape[0]
    scale = rms(optimal)
    threshold = max(config.min_signal or 0.0, 1e-9)
    if n < _MIN_STEPS:
        return _uninformative(f"fewer than {_MIN_STEPS} steps")
    if scale < threshold:
        return _uninformative(f"the optimal labels barely move (rms below {threshold:.3g}): no gain or timing")
    # A person whose labels never move (all zero: the wheel never turned) is measured like anyone else: gain 0,
    # floored below at gain_range[0] (step 5), the limit of under-correction; only the delay has nothing to see.
    window = None if config.window_s is None else max(1, int(round(config.window_s / dt)))
    limit = config.label_limit
    x = person / scale

    def expected(log_gain: float) -> np.ndarray:
        # What a teacher of this gain would give, in units of rms(o): g * o, saturated at the limit.
        return _saturate(np.exp(log_gain) * optimal, limit) / scale

    def warp_cost(log_gain: float) -> float:
        return warping_cost(x, expected(log_gain), window)

    # Step 1: the gain that makes the person's and the expected series most alike under warping;
    # a coarse grid first, so that the golden-section search starts in the right bracket.
    grid = np.linspace(np.log(config.gain_range[0]), np.log(config.gain_range[1]), config.gain_grid)
    best = int(np.argmin([warp_cost(g) for g in grid]))
    low, high = grid[max(best - 1, 0)], grid[min(best + 1, len(grid) - 1)]
    log_gain = _golden_minimum(warp_cost, low, high, config.gain_iterations)

    y = expected(log_gain)
    i, j = _inside(warping_path(x, y, window), n)
    if i.shape[0] < 3:
        return _uninformative("the warp leaves fewer than 3 aligned steps")

    slope = np.abs(np.gradient(x))[i] * np.abs(np.gradient(y))[j]
    timing_weight = float(slope.sum())
    delay = float(dt * np.sum(slope * (i - j)) / timing_weight) if timing_weight > 0 else float("nan")

    # Step 5: least-squares gain on the aligned pairs where neither the person nor the expected
    # label is at the limit (a saturated pair only says "at least this much").
    a, o = person[i], optimal[j]
    if limit is None:
        free = np.ones(i.shape[0], dtype=bool)
    else:
        free = (np.abs(a) < config.saturation_fraction * limit) & (
            np.abs(np.exp(log_gain) * o) < config.saturation_fraction * limit
        )
    energy = float(np.sum(o[free] ** 2))
    if free.sum() >= max(3, config.min_free_fraction * i.shape[0]) and energy > 0:
        gain = float(np.sum(a[free] * o[free]) / energy)
        # A gain <= 0 (the person steers against the optimal) has no log; floor it at a tiny positive
        # gain so it reads as extreme under-correction instead of vanishing from the aggregate.
        over_under = float(np.log(max(gain, config.gain_range[0])))
    else:  # nearly everything saturated: the warp's gain (from the transitions) is all we have
        over_under = float(log_gain)
        energy = float(np.sum(o**2)) * 0.25
    note = "" if np.isfinite(delay) else _CONSTANT if np.ptp(person) == 0 else _NO_TIMING
    return TaskStyle(over_under, delay, energy, timing_weight, int(i.shape[0]), note)


def measure_task_multi(
    labels, optimal_labels, dt: float, config: StyleMeasureConfig = StyleMeasureConfig()
) -> TaskStyle:
    """:func:`measure_task` for ``(T, k)`` labels: each dimension alone, then weight-averaged."""
    labels = np.asarray(labels, dtype=float)
    optimal = np.asarray(optimal_labels, dtype=float)
    if labels.ndim == 1:
        return measure_task(labels, optimal, dt, config)
    parts = [measure_task(labels[:, d], optimal[:, d], dt, config) for d in range(labels.shape[1])]
    return _combine(parts)


def _combine(parts: list[TaskStyle]) -> TaskStyle:
    gain = [p for p in parts if p.gain_weight > 0 and np.isfinite(p.over_under)]
    timing = [p for p in parts if p.delay_weight > 0 and np.isfinite(p.delay)]
    if not gain:
        return _uninformative("; ".join(dict.fromkeys(p.note for p in parts if p.note)))
    gw = np.array([p.gain_weight for p in gain])
    over_under = float(np.sum(gw * [p.over_under for p in gain]) / gw.sum())
    if timing:
        tw = np.array([p.delay_weight for p in timing])
        delay, timing_weight = float(np.sum(tw * [p.delay for p in timing]) / tw.sum()), float(tw.sum())
    else:
        delay, timing_weight = float("nan"), 0.0
    note = "" if timing else "; ".join(dict.fromkeys(p.note for p in parts if p.note))
    return TaskStyle(over_under, delay, float(gw.sum()), timing_weight, int(sum(p.pairs for p in parts)), note)
