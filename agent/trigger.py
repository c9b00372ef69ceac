"""When an agent publishes its w with `network.trigger = "event"`.

Each receiver predicts a neighbour from its newest sample (w_j, t_j) as w_j + w*' (t - t_j)
(held at w_j with `network.prediction = "none"`), with the fleet's speeds w*'. The sender knows
that sample, the speeds and the mode, so it knows what its neighbours believe of it without
hearing from them, and it publishes at a tick when

- the belief is off: max_k |w_k(t) - (w_k(t_j) + w_k*' (t - t_j))| > c0 + c1 exp(-alpha t)
  (the decaying part lets the transient, when every w is moving, go out coarsely; c0 is the
  accuracy kept once the fleet has converged),
- or the next tick would leave it silent for longer than `heartbeat` (liveness: the receivers'
  neighbour timeout and loss counts rest on it),
- or the belief is unknown or no longer holds: nothing published yet (start, join, restart: a new
  incarnation), the agent was not ready to publish, or a reconfiguration changed the speeds
  (``reset``).

On the converged path every w_k grows at w_k*' exactly, the prediction is exact and only the
heartbeat speaks; during the transient |w' - w*'| is large and events come at up to one per tick.
"""

from __future__ import annotations

import math
from collections import Counter

from dgvf.core.scenario.schema import EventTrigger as EventSpec

from .neighbours import believed_speeds, predicted


class EventTrigger:
    def __init__(self, spec: EventSpec, period: float, predict: bool):
        self.c0, self.c1, self.alpha = spec.c0, spec.c1, spec.alpha
        self.heartbeat = spec.heartbeat
        self.period = period            # simulated seconds per tick
        self.predict = predict          # the receivers' mode: nominal prediction, or hold
        self.t_last: float | None = None  # the last published sample (None: receivers know nothing)
        self.w_last: tuple[float, ...] = ()
        self.unknown = "start"          # why the receivers know nothing: "start", or "reset" after a publication
        self.why: Counter[str] = Counter()  # publications by reason, for the agent's last log line

    def threshold(self, t: float) -> float:
        return self.c0 + self.c1 * math.exp(-self.alpha * t)

    def reset(self) -> None:
        """What the receivers predict of this agent has changed or lapsed: publish at the next tick."""
        if self.t_last is not None:
            self.t_last, self.unknown = None, "reset"

    def error(self, t: float, w, speeds) -> float:
        """max_k |w_k(t) - predicted_k(t)|, what the receivers get wrong about this agent now."""
        belief = predicted(self.w_last, self.t_last, t, believed_speeds(speeds, self.predict))
        return max(abs(a - b) for a, b in zip(w, belief, strict=True))

    def due(self, t: float, w, speeds) -> bool:
        """Whether to publish w at this tick (time t); a True is taken as published."""
        if self.t_last is None:
            why = self.unknown
        elif t - self.t_last + self.period > self.heartbeat + 1e-9:  # the next tick would be too late
            why = "heartbeat"
        elif self.error(t, w, speeds) > self.threshold(t):
            why = "event"
        else:
            return False
        self.why[why] += 1
        self.t_last, self.w_last = t, tuple(w)
        return True
