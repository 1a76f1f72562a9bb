# Conventional multi-stage build, for machines that can pull base images. (The development and CI
# machines cannot: they use build-image.sh, which imports the locally built binary instead.)
#   docker build -f deploy/docker/Dockerfile -t cursus .
FROM rust:1-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --bin cursus && strip --strip-all target/release/cursus

FROM debian:bookworm-slim
RUN useradd --uid 1000 --home-dir /data --create-home cursus
COPY --from=build /src/target/release/cursus /bin/cursus
USER cursus
WORKDIR /data
ENTRYPOINT ["/bin/cursus"]
