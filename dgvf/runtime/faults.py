"""Receive-side link impairments with tc netem's semantics (docs/faults.md).

Each directed link (sender -> receiver) gets its own :class:`LinkImpairment`, seeded from
(faults.seed, receiver, sender), so a run repeats and every link is impaired on its own.
For each message that arrives from the network, ``admit`` returns the times at which the
receiver may use it: none (lost), one (delayed), or two (duplicated).

- delay: time_ms + jitter_ms * D, D from the distribution (uniform on [-1, 1] as netem draws
  without a table, standard normal, pareto, paretonormal), correlated as netem does:
  rnd = (1 - rho) U + rho last;
- loss: Bernoulli(percent) with the same correlation, or Gilbert-Elliott (p, r, 1-h, 1-k) with
  netem's transition-then-loss order;
- duplicate: a second copy with the same delay;
- reorder: with gap G, every G-th message skips the delay with probability percent (netem's rule;
  the default gap is 1).

Delays are in simulated milliseconds; with a time scale X they last time_ms / X of wall time.
"""

from __future__ import annotations

import math
import random

from dgvf.core.scenario.links import LinkSpec, link_spec  # noqa: F401 (re-exported)


class _Correlated:
    """netem's correlated uniform: rnd = (1 - rho) U + rho last."""

    def __init__(self, rng: random.Random, correlation_pct: float):
        self.rng, self.rho, self.last = rng, correlation_pct / 100.0, rng.random()

    def __call__(self) -> float:
        u = self.rng.random()
        if self.rho:
            u = (1.0 - self.rho) * u + self.rho * self.last
        self.last = u
        return u


def _normal(u1: float, u2: float) -> float:
    return math.sqrt(-2.0 * math.log(max(u1, 1e-300))) * math.cos(2.0 * math.pi * u2)


class LinkImpairment:
    """The impairment of one directed link; ``admit(now)`` -> times the message may be used."""

    def __init__(self, spec: LinkSpec, seed: int, receiver: int, sender: int, time_scale: float = 1.0):
        self.spec = spec
        self.scale = time_scale
        rng = random.Random(f"faults/{seed}/{receiver}/{sender}")
        self.rng = rng
        d = spec.delay
        self._delay_u = _Correlated(rng, d.correlation_pct) if d else None
        self._loss_u = _Correlated(rng, spec.loss.correlation_pct) if spec.loss else None
        self._ge_bad = False
        self._reorder_counter = 0
        self.dropped = 0
        self.duplicated = 0

    def _delay_s(self) -> float:
        d = self.spec.delay
        if d is None or (d.time_ms == 0 and d.jitter_ms == 0):
            return 0.0
        u = self._delay_u()
        if d.distribution == "uniform":
            z = 2.0 * u - 1.0
        elif d.distribution == "normal":
            z = _normal(u, self.rng.random())
        else:
            # Pareto with shape 3, normalised to mean 0 and standard deviation 1 (x_m = 2/3):
            # mean 1, std sqrt(3)/3 before normalising; paretonormal mixes 1/4 normal, 3/4 pareto.
            pareto = ((2.0 / 3.0) / max(1.0 - u, 1e-12) ** (1.0 / 3.0) - 1.0) / (math.sqrt(3.0) / 3.0)
            if d.distribution == "pareto":
                z = pareto
            else:
                z = 0.25 * _normal(self.rng.random(), self.rng.random()) + 0.75 * pareto
        return max(0.0, d.time_ms + d.jitter_ms * z) / 1000.0 / self.scale

    def _lost(self) -> bool:
        if self.spec.loss is not None:
            return self._loss_u() < self.spec.loss.percent / 100.0
        ge = self.spec.loss_gemodel
        if ge is not None:
            p = ge.p / 100.0
            r = (100.0 - ge.p if ge.r is None else ge.r) / 100.0
            if not self._ge_bad:
                if self.rng.random() < p:
                    self._ge_bad = True
                return self.rng.random() < ge.one_k / 100.0
            if self.rng.random() < r:
                self._ge_bad = False
            return self.rng.random() < ge.one_h / 100.0
        return False

    def admit(self, now: float) -> list[float]:
        """Wall times at which a message arriving now may be used (empty: dropped)."""
        if self._lost():
            self.dropped += 1
            return []
        delay = self._delay_s()
        ro = self.spec.reorder
        if ro is not None and ro.percent > 0:
            gap = ro.gap or 1
            if self._reorder_counter >= gap - 1 and self.rng.random() < ro.percent / 100.0:
                delay = 0.0  # sent at once, ahead of the delayed ones
                self._reorder_counter = 0
            else:
                self._reorder_counter += 1
        times = [now + delay]
        dup = self.spec.duplicate
        if dup is not None and self.rng.random() < dup.percent / 100.0:
            self.duplicated += 1
            times.append(now + delay)
        return times


def gemodel_mean_loss(p: float, r: float, one_h: float = 100.0, one_k: float = 0.0) -> float:
    """Mean loss of netem's Gilbert-Elliott model (percent in, fraction out)."""
    p, r, h1, k1 = p / 100, r / 100, one_h / 100, one_k / 100
    return (p * h1 + r * k1) / (p + r)
