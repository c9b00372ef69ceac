# dgvf's images, built by `dgvf up` (dgvf/runtime/containers/images.py) with the repository as context:
#   --target robot    agents, the target and the epoch barrier: Python, msgspec, eclipse-zenoh, dgvf
#   --target monitor  the same plus the Rerun SDK (without its viewer: the monitor writes a file) and
#                     mcap (the recorder, `dgvf record`)
#   --target plant    the same as robot plus numpy, MuJoCo and numba: `dgvf plant --engine mujoco`
# BASE_IMAGE: Python 3.11 with venv, e.g. the Debian base of deploy/base-image.sh (no registry
# needed) or python:3.11-slim. Wheels only: no compiler anywhere.
# Layers: base | dependencies (change with deploy/requirements-*.txt) | dgvf (changes with the code).
ARG BASE_IMAGE=dgvf-base:bookworm
FROM ${BASE_IMAGE} AS tools
# pip lives in /opt/tools and installs into /opt/venv, which gets no pip or setuptools of its own.
RUN python3 -m venv /opt/tools && python3 -m venv --without-pip /opt/venv
ENV PIP_DISABLE_PIP_VERSION_CHECK=1 PIP_NO_CACHE_DIR=1 PIP_CERT=/etc/ssl/certs/ca-certificates.crt \
    PIP_ONLY_BINARY=:all:

FROM tools AS deps-robot
COPY deploy/requirements-robot.txt /opt/req/
RUN /opt/tools/bin/pip --python /opt/venv/bin/python install -r /opt/req/requirements-robot.txt

FROM tools AS app
COPY pyproject.toml README.md /src/
COPY dgvf /src/dgvf
COPY agent /src/agent
COPY target /src/target
COPY monitor /src/monitor
COPY plant /src/plant
COPY recorder /src/recorder
# setuptools (the build backend) comes as a wheel into pip's isolated build environment
RUN PIP_ONLY_BINARY= /opt/tools/bin/pip install --no-deps --target /opt/app /src

FROM ${BASE_IMAGE} AS robot
COPY --from=deps-robot /opt/venv /opt/venv
COPY --from=app /opt/app /opt/app
ENV PATH=/opt/venv/bin:$PATH PYTHONPATH=/opt/app PYTHONDONTWRITEBYTECODE=1 DGVF_CACHE_DIR=/var/cache/dgvf
ENTRYPOINT ["python", "-m", "dgvf.cli"]

FROM deps-robot AS deps-monitor
COPY deploy/requirements-monitor.txt /opt/req/
RUN /opt/tools/bin/pip --python /opt/venv/bin/python install -r /opt/req/requirements-monitor.txt \
    && rm -rf /opt/venv/lib/python3*/site-packages/rerun_cli /opt/venv/bin/rerun

FROM ${BASE_IMAGE} AS monitor
COPY --from=deps-monitor /opt/venv /opt/venv
COPY --from=app /opt/app /opt/app
ENV PATH=/opt/venv/bin:$PATH PYTHONPATH=/opt/app PYTHONDONTWRITEBYTECODE=1 DGVF_CACHE_DIR=/var/cache/dgvf
ENTRYPOINT ["python", "-m", "dgvf.cli"]

FROM deps-robot AS deps-plant
COPY deploy/requirements-plant.txt /opt/req/
RUN /opt/tools/bin/pip --python /opt/venv/bin/python install -r /opt/req/requirements-plant.txt

FROM ${BASE_IMAGE} AS plant
COPY --from=deps-plant /opt/venv /opt/venv
COPY --from=app /opt/app /opt/app
# numba's cache of the onboard controllers, compiled when the plant first starts
ENV PATH=/opt/venv/bin:$PATH PYTHONPATH=/opt/app PYTHONDONTWRITEBYTECODE=1 DGVF_CACHE_DIR=/var/cache/dgvf \
    NUMBA_CACHE_DIR=/tmp/numba
ENTRYPOINT ["python", "-m", "dgvf.cli"]
