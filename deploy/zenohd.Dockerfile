# The Zenoh router (zenohd, the official Rust router) on dgvf's base image: one layer with the
# binary on top of the layers the other images share. Built by `dgvf up` with a context holding
# only the binary (dgvf/runtime/containers/images.py).
ARG BASE_IMAGE=dgvf-base:bookworm
FROM ${BASE_IMAGE}
COPY zenohd /usr/local/bin/zenohd
EXPOSE 7447
ENTRYPOINT ["zenohd"]
