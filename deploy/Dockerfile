# dgvf in a container: every service of docker-compose.yml runs this image with a different command.
# BASE_IMAGE: any image with Python >= 3.11 and pip, e.g. python:3.11-slim from a registry, or the
# offline Debian base built by deploy/base-image.sh (no registry needed).
ARG BASE_IMAGE=python:3.11-slim
FROM ${BASE_IMAGE}
ENV PYTHONDONTWRITEBYTECODE=1 PIP_DISABLE_PIP_VERSION_CHECK=1 DGVF_CACHE_DIR=/var/cache/dgvf
WORKDIR /opt/dgvf
COPY pyproject.toml README.md ./
COPY dgvf dgvf
COPY agent agent
COPY target target
COPY monitor monitor
RUN python3 -m venv /opt/venv && /opt/venv/bin/pip install --no-cache-dir . \
    && /opt/venv/bin/dgvf check paper-experiment-circle > /dev/null
ENV PATH=/opt/venv/bin:$PATH
ENTRYPOINT ["dgvf"]
