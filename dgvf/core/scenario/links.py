"""Which faults a scenario puts on each directed link (sender -> receiver).

Scenario semantics only (the random draws of the impairments are dgvf.runtime.faults): the base
`[faults]`, then every `[[faults.links]]` table whose `to` and `from` match, key by key; and
whether a scheduled partition or isolation cuts a link.
"""

from __future__ import annotations

from dataclasses import dataclass

from dgvf.core.scenario import schema as sc

FIELDS = ("delay", "loss", "loss_gemodel", "duplicate", "reorder")


@dataclass(frozen=True)
class LinkSpec:
    delay: sc.Delay | None = None
    loss: sc.Loss | None = None
    loss_gemodel: sc.LossGemodel | None = None
    duplicate: sc.Duplicate | None = None
    reorder: sc.Reorder | None = None

    @property
    def active(self) -> bool:
        return any(getattr(self, k) is not None for k in FIELDS)

    @property
    def total_loss(self) -> bool:
        """Nothing gets through (100 % loss, or a Gilbert-Elliott model that loses in both states)."""
        ge = self.loss_gemodel
        return (self.loss is not None and self.loss.percent >= 100.0) or (
            ge is not None and ge.one_h >= 100.0 and ge.one_k >= 100.0)


def link_spec(faults: sc.Faults | None, receiver: int, sender: int) -> LinkSpec:
    """The faults on the link into ``receiver`` from ``sender``: the base, then matching overrides."""
    if faults is None:
        return LinkSpec()
    fields = {k: getattr(faults, k) for k in FIELDS}
    for link in faults.links:
        if (link.to is None or receiver in link.to) and (link.from_ is None or sender in link.from_):
            for k in fields:
                if getattr(link, k) is not None:
                    fields[k] = getattr(link, k)
                    if k == "loss":
                        fields["loss_gemodel"] = None
                    elif k == "loss_gemodel":
                        fields["loss"] = None
    return LinkSpec(**fields)


def cuts(entry, receiver: int, sender: int) -> bool:
    """Whether a scheduled partition or isolation stops messages from ``sender`` reaching ``receiver``."""
    if isinstance(entry, sc.PartitionFault):
        side = {r: g for g, group in enumerate(entry.groups) for r in group}
        return receiver in side and sender in side and side[receiver] != side[sender]
    if isinstance(entry, sc.IsolateFault):
        return receiver in entry.robots or sender in entry.robots
    return False


def dead_links(s, t: float | None = None) -> list[tuple[int, int]]:
    """Directed links (sender, receiver) of the graph that carry nothing: a total static loss, or,
    at time t, a scheduled cut."""
    faults = s.spec.faults
    schedule = faults.schedule if faults is not None else []
    dead = []
    for i in range(s.count):
        for j in s.graph.neighbours[i]:
            cut = t is not None and any(
                e.at <= t < (e.at + e.duration if e.duration is not None else float("inf")) and cuts(e, i, j)
                for e in schedule)
            if cut or link_spec(faults, i, j).total_loss:
                dead.append((j, i))
    return dead
