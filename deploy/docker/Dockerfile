# Conventional multi-stage build, for machines that can pull base images. (The development and CI
# machines cannot: they use build-image.sh, which imports the locally built binary instead; both
# images run as the same user and carry the same labels.)
#   docker build -f deploy/docker/Dockerfile -t cursus \
#     --build-arg REVISION="$(git rev-parse HEAD)" --build-arg SOURCE=<repository URL> .
FROM rust:1-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --bin cursus && strip --strip-all target/release/cursus

FROM debian:bookworm-slim
# The workspace's version (Cargo.toml), the commit and the repository it was built from.
ARG VERSION=0.1.0
ARG REVISION=unknown
ARG SOURCE=
LABEL org.opencontainers.image.title="cursus" \
      org.opencontainers.image.description="Curriculum search for reinforcement learning: cursus run, coordinator and worker" \
      org.opencontainers.image.version="${VERSION}" \
      org.opencontainers.image.revision="${REVISION}" \
      org.opencontainers.image.source="${SOURCE}" \
      org.opencontainers.image.licenses="Apache-2.0"
# The user cursus, uid and gid 1000: the pods' runAsUser/runAsGroup (deploy/k8s). /data, the
# working directory, is its own, so a fresh volume mounted there is writable by it.
RUN useradd --uid 1000 --user-group --home-dir /data --create-home cursus
COPY --from=build /src/target/release/cursus /bin/cursus
USER 1000:1000
WORKDIR /data
ENTRYPOINT ["/bin/cursus"]
