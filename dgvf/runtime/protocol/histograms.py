"""The statistics a receiver keeps per link: latency and information-age histograms (they travel
in ``Stats``), and their quantiles for the summary."""

from __future__ import annotations

import math

# Log-spaced histogram bins for latencies: 0.01 ms to 10 s, 10 bins per decade.
LATENCY_EDGES_MS = tuple(0.01 * 10 ** (k / 10) for k in range(61))


def latency_bin(ms: float) -> int:
    if not ms > LATENCY_EDGES_MS[0]:   # also nan
        return 0
    if ms >= LATENCY_EDGES_MS[-1]:
        return len(LATENCY_EDGES_MS) - 2
    k = int(10 * math.log10(ms / 0.01))
    return min(k, len(LATENCY_EDGES_MS) - 2)


def histogram_quantile(counts: list[int], q: float) -> float | None:
    """Quantile q (0..1) of a histogram over LATENCY_EDGES_MS, interpolated in its bin (ms)."""
    total = sum(counts)
    if total == 0:
        return None
    target = q * total
    acc = 0
    for k, c in enumerate(counts):
        if acc + c >= target and c > 0:
            lo, hi = LATENCY_EDGES_MS[k], LATENCY_EDGES_MS[k + 1]
            frac = (target - acc) / c
            return lo * (hi / lo) ** frac  # geometric inside a log bin
        acc += c
    return LATENCY_EDGES_MS[-1]


def empty_histogram() -> list[int]:
    return [0] * (len(LATENCY_EDGES_MS) - 1)


# Information age counts whole periods: every agent's tick k is at simulated time k T (on the
# shared grid or staggered), so the value used at a tick is exactly a whole number of periods
# old (log bins would blur 80 ms into 79-100 ms).
AGE_BINS = 64  # 0, 1, ..., 63 periods; the last bin holds 63 or more


def age_bin(periods: float) -> int:
    return min(max(0, round(periods)), AGE_BINS - 1)


def empty_age_histogram() -> list[int]:
    return [0] * AGE_BINS


def age_quantile(counts: list[int], q: float, period_ms: float) -> float | None:
    """Quantile q (0..1) of an age histogram, in ms: the smallest age with that share at or below it."""
    total = sum(counts)
    if total == 0:
        return None
    acc = 0
    for k, c in enumerate(counts):
        acc += c
        if acc >= q * total:
            return k * period_ms
    return (AGE_BINS - 1) * period_ms
