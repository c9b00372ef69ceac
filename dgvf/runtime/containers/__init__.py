"""Containers: `dgvf up SCENARIO` runs a scenario with every process its own container.

    docker.py    the docker and docker-compose command lines (subprocesses, no SDK)
    images.py    the images, built when missing and cached: Debian base, robot, monitor, zenohd
    scenario.py  the scenario as the containers get it, and its fault schedule (parsed here for now)
    compose.py   sites and the generated docker-compose file
    barrier.py   the start barrier (the shared epoch), a service of its own
    chaos.py     real faults on containers: kill, pause, disconnect, packet loss
    driver.py    the fault schedule acted out on a running deployment
    project.py   a compose project that is up: its containers, states, logs, removal
    recovery.py  when the fleet was back within tolerance, from the monitor's recording
    up.py        `dgvf up`: build, generate, start, follow, fault, summarise, tear down
    cli.py       the `dgvf up` subcommand

docs/deployment.md explains how to use it and what was measured.
"""
