"""Subcommands of the distributed runtime (router, agent, target, monitor, run): issue 3."""


def add_commands(sub) -> None:
    return None
