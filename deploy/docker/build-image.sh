#!/usr/bin/env bash
# Builds the container image `cursus:local` (or $IMAGE) from this checkout alone, without pulling a
# base image: the release `cursus` binary and the shared libraries it links (glibc, libgcc_s, libm,
# the loader) are laid out as a root filesystem and imported with `docker import`. The binary is
# stripped on the way in (the release profile keeps line tables for backtraces: ~48 MB unstripped,
# ~9 MB stripped). Prints the build time and the image size.
#
#   deploy/docker/build-image.sh            # builds target/release/cursus first ($CARGO_TARGET_DIR/release/cursus when set)
#   IMAGE=registry.example/cursus:1 deploy/docker/build-image.sh
#
# Where a registry is reachable, deploy/docker/Dockerfile is the conventional alternative.
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
image="${IMAGE:-cursus:local}"

start=$SECONDS
cargo build --release --manifest-path "$root/Cargo.toml" --bin cursus
built=$SECONDS
target="${CARGO_TARGET_DIR:-$root/target}" # where cargo builds, a relative one from here as cargo takes it
case "$target" in /*) ;; *) target="$PWD/$target" ;; esac
binary="$target/release/cursus"

rootfs="$(mktemp -d)"
trap 'rm -rf "$rootfs"' EXIT
mkdir -p "$rootfs/bin" "$rootfs/etc" "$rootfs/data" "$rootfs/tmp"
chmod 1777 "$rootfs/tmp"
strip --strip-all -o "$rootfs/bin/cursus" "$binary"
# Every library the binary needs, at the path the loader looks for it.
for library in $(ldd "$binary" | awk '/=>/ { print $3 } $1 ~ /ld-linux/ { print $1 }'); do
  mkdir -p "$rootfs$(dirname "$library")"
  cp -L "$library" "$rootfs$library"
done
echo "cursus:x:1000:1000:cursus:/data:/bin/cursus" > "$rootfs/etc/passwd"
echo "cursus:x:1000:" > "$rootfs/etc/group"

tar -C "$rootfs" --numeric-owner -c . | docker import \
  --change 'ENTRYPOINT ["/bin/cursus"]' \
  --change 'WORKDIR /data' \
  --change 'ENV RUST_LOG=info' \
  - "$image" >/dev/null
mib() { awk -v bytes="$1" 'BEGIN { printf "%.1f MiB", bytes / 1048576 }'; }
size="$(docker image inspect --format '{{.Size}}' "$image")"
echo "built image $image: $(mib "$size") ($size bytes; binary $(mib "$(stat -c %s "$rootfs/bin/cursus")") stripped," \
  "from $(mib "$(stat -c %s "$binary")")) in $((SECONDS - start)) s (cargo build $((built - start)) s)"
