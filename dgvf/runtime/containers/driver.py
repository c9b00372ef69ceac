"""The fault schedule acted out on a running deployment (chaos.py does the acting).

    partition        groups that are whole sites: the routers of the sites cut off from site a
                     leave the inter-site network (``wan``), and come back to heal
    isolate          the robots' containers leave their site's network, then come back
    link             loss = { percent }: iptables drops that share of the packets into ``to``'s
                     container and out of ``from``'s (all robot traffic goes through the router, so
                     this is the robot's own link, whoever the sender); delay stays in the application
    kill             SIGKILL the robots' containers; started again at the heal
    pause            docker pause, then unpause
    router_restart   SIGKILL the site's router; started again at the heal (at once without a duration)
    target_blackout  the target's container leaves its network, then comes back
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from dgvf.core.scenario import ScenarioError
from dgvf.runtime.containers import chaos
from dgvf.runtime.containers.compose import WAN, Plan, Site
from dgvf.runtime.containers.project import Deployment
from dgvf.runtime.containers.scenario import Fault


@dataclass(frozen=True)
class Step:
    t: float                      # simulated time
    fault: Fault
    heal: bool
    act: Callable[[], None]

    def describe(self) -> str:
        return f"{'heal' if self.heal else 'fault'} {self.fault.key}: {self.fault.describe()}"


def cut_sites(fault: Fault, plan: Plan, source: str) -> list[Site]:
    """The sites a partition cuts off from site a; an error if its groups are not whole sites."""
    key = f"{fault.key}.groups"
    if len(plan.sites) == 1:
        raise ScenarioError(source, key, "in containers a partition cuts the link between sites, and this "
                            "run has one site (use --sites 2 or --site b=...; isolate cuts single robots)")
    groups = [set(g) for g in fault.groups]
    rest = set(range(plan.robots)) - set().union(*groups)
    if rest:
        groups.append(rest)  # the robots not listed hear each other
    cut = []
    for g in groups:
        sites = [s for s in plan.sites if set(s.robots) & g]
        if any(not set(s.robots) <= g for s in sites):
            layout = "; ".join(f"{s.name}: {list(s.robots)}" for s in plan.sites)
            raise ScenarioError(source, key, f"group {sorted(g)} splits a site; in containers each group "
                                f"is whole sites ({layout})")
        if plan.home not in sites:
            if len(sites) > 1:
                raise ScenarioError(source, key, f"group {sorted(g)} spans sites {[s.name for s in sites]} "
                                    "without site a; their routers link only through site a's")
            cut += sites
    return cut


def steps(schedule: list[Fault], dep: Deployment, source: str) -> list[Step]:
    """Every fault and heal as a step in time; raises ScenarioError for what containers cannot do."""
    plan = dep.plan
    out: list[Step] = []
    for f in schedule:
        apply, heal = _actions(f, dep, source)
        out.append(Step(f.at, f, False, apply))
        if f.heals_at is not None:
            out.append(Step(f.heals_at, f, True, heal))
        if f.at > plan.duration:
            raise ScenarioError(source, f"{f.key}.at",
                                f"{f.at:g} s is after the end of the run ({plan.duration:g} s)")
    return sorted(out, key=lambda s: (s.t, s.heal))


def _actions(f: Fault, dep: Deployment, source: str):
    plan = dep.plan
    agents = [f"agent-{i}" for i in f.robots]
    if f.kind == "kill":
        return (lambda: [chaos.kill(dep.container(a)) for a in agents],
                lambda: [chaos.start(dep.container(a)) for a in agents])
    if f.kind == "pause":
        return (lambda: [chaos.pause(dep.container(a)) for a in agents],
                lambda: [chaos.unpause(dep.container(a)) for a in agents])
    if f.kind == "isolate":
        return _off_network([(f"agent-{i}", plan.site_of(i).network) for i in f.robots], dep)
    if f.kind == "partition":
        return _off_network([(s.router, WAN) for s in cut_sites(f, plan, source)], dep)
    if f.kind == "target_blackout":
        if not plan.target:
            raise ScenarioError(source, f.key, "target_blackout, but the scenario has no target")
        return _off_network([("target", plan.home.network)], dep)
    if f.kind == "router_restart":
        names = [s.name for s in plan.sites]
        site = f.site or plan.home.name
        if site not in names:
            raise ScenarioError(source, f"{f.key}.site",
                                f"no site {site!r} in this run (sites {', '.join(names)})")
        router = f"router-{site}"
        return (lambda: chaos.kill(dep.container(router)), lambda: chaos.start(dep.container(router)))
    if f.kind == "link":
        if not f.to and not f.from_:
            raise ScenarioError(source, f.key, "a link fault needs `to` or `from` (robot ids)")
        rules = [(f"agent-{i}", "in") for i in f.to] + [(f"agent-{i}", "out") for i in f.from_]
        pct = f.loss_percent
        return (lambda: [chaos.add_loss(dep.container(a), pct, d) for a, d in rules],
                lambda: [chaos.remove_loss(dep.container(a), pct, d) for a, d in rules])
    # the schema has no more kinds
    raise ScenarioError(source, f"{f.key}.kind", f"{f.kind} is not handled in containers")


def _off_network(pairs: list[tuple[str, str]], dep: Deployment):
    saved: dict[tuple[str, str], list[str]] = {}

    def apply():
        for service, net in pairs:
            saved[service, net] = chaos.disconnect(dep.container(service), dep.network(net))

    def heal():
        for service, net in pairs:
            chaos.connect(dep.container(service), dep.network(net), saved.get((service, net), [service]))

    return apply, heal
