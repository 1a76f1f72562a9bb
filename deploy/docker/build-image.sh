#!/usr/bin/env bash
# Builds the container image `cursus:local` (or $IMAGE) from this checkout alone, without pulling a
# base image: the release `cursus` binary and the shared libraries it links (glibc, libgcc_s, libm,
# the loader) are laid out as a root filesystem and imported with `docker import`. The binary is
# stripped on the way in (~17 MiB unstripped, ~13 MiB stripped). Like deploy/docker/Dockerfile's image, it runs as the user cursus (uid and gid
# 1000, which the Kubernetes pods' runAsUser names), owner of the working directory /data (so that
# a fresh volume mounted there is writable by it), and carries the OCI labels
# (org.opencontainers.image.*). Prints the build time and the image size.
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
version="$(sed -n 's/^version = "\(.*\)"$/\1/p' "$root/Cargo.toml" | head -n 1)"
revision="$(git -C "$root" rev-parse HEAD 2>/dev/null || echo unknown)"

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

# The archive: every file root's, but /data the user's (whoever runs this script, root or not).
python3 - "$rootfs" <<'PY' | docker import \
  --change 'ENTRYPOINT ["/bin/cursus"]' \
  --change 'WORKDIR /data' \
  --change 'USER 1000:1000' \
  --change 'ENV RUST_LOG=info' \
  --change 'LABEL org.opencontainers.image.title="cursus"' \
  --change 'LABEL org.opencontainers.image.description="Curriculum search for reinforcement learning: cursus run, coordinator and worker"' \
  --change "LABEL org.opencontainers.image.version=\"$version\"" \
  --change "LABEL org.opencontainers.image.revision=\"$revision\"" \
  --change 'LABEL org.opencontainers.image.licenses="Apache-2.0"' \
  - "$image" >/dev/null
import sys, tarfile

def owner(member):
    member.uid = member.gid = 1000 if member.name in ("./data", "data") else 0
    member.uname = member.gname = ""
    return member

with tarfile.open(fileobj=sys.stdout.buffer, mode="w|") as archive:
    archive.add(sys.argv[1], arcname=".", filter=owner)
PY
mib() { awk -v bytes="$1" 'BEGIN { printf "%.1f MiB", bytes / 1048576 }'; }
size="$(docker image inspect --format '{{.Size}}' "$image")"
echo "built image $image: $(mib "$size") ($size bytes; binary $(mib "$(stat -c %s "$rootfs/bin/cursus")") stripped," \
  "from $(mib "$(stat -c %s "$binary")")) in $((SECONDS - start)) s (cargo build $((built - start)) s)"
