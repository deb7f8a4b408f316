#!/usr/bin/env bash
# The real Blender program (Debian trixie's Blender 4.3, Python 3.13) in a Debian root
# outside the checkout, for `make test-blender` and `make test-ui`; its python3.13 (with
# python3.13-venv) also runs `make test-matrix`'s Python 3.13 lanes on a host without one.
#
#   tools/blender_root.sh prepare         create the root unless its stamp is there
#   tools/blender_root.sh run CMD [ARG…]  run CMD inside the root (the root prepared first)
#   tools/blender_root.sh path            print the root's directory
#   tools/blender_root.sh ready           exit 0 if the root is prepared, 1 if not
#
# FLAP_BLENDER_ROOT  the root's directory (default /var/tmp/flap-blender-root)
# FLAP_DEBIAN_MIRROR the Debian mirror (default http://deb.debian.org/debian)
#
# `run` mounts /proc, /sys, /dev (with /dev/pts and /dev/shm) and a fresh /tmp in a private
# mount namespace (unshare), and binds the checkout at its own path inside the root (and
# ../shared beside it, read-only, where it exists), so paths
# given to CMD are the same inside and out. CMD gets a clean environment with
# FLAP_IN_BLENDER_ROOT=1 (pass more with `run env NAME=VALUE… CMD`). The mounts go when CMD
# ends, however it ends (even killed): they belong to the namespace, not to the host.
# Needs root (debootstrap, chroot, mount).
set -euo pipefail

ROOT_DIR=${FLAP_BLENDER_ROOT:-/var/tmp/flap-blender-root}
MIRROR=${FLAP_DEBIAN_MIRROR:-http://deb.debian.org/debian}
SUITE=trixie
PACKAGES=(blender python3-numpy python3.13-venv libgl1-mesa-dri libegl1 libglx-mesa0 xvfb xauth x11-apps imagemagick)
# The stamp names what was installed: another package list makes a new root.
STAMP="$ROOT_DIR/.flap-root-stamp"
STAMP_TEXT="$SUITE ${PACKAGES[*]}"
REPO=$(cd "$(dirname "$0")/.." && pwd -P)

log() { printf 'blender_root: %s\n' "$*" >&2; }

need_root() {
    if [ "$(id -u)" != 0 ]; then
        log "needs root (debootstrap, chroot, mount)"
        exit 2
    fi
}

# Run "$@" in a private mount namespace with the root's pseudo file systems mounted.
in_root() {
    unshare --mount --propagation private -- /bin/bash -euo pipefail -c '
        root=$1 repo=$2; shift 2
        mount -t proc proc "$root/proc"
        mount --rbind /sys "$root/sys"
        mount --rbind /dev "$root/dev"
        mount -t tmpfs -o mode=1777 tmpfs "$root/tmp"
        mkdir -p "$root$repo"
        mount --bind "$repo" "$root$repo"
        shared=$(dirname "$repo")/shared  # the rigs the tests fly, read-only beside the checkout
        if [ -d "$shared" ]; then
            mkdir -p "$root$shared"
            mount --bind -o ro "$shared" "$root$shared"
        fi
        exec chroot "$root" /usr/bin/env -i HOME=/root LANG=C.UTF-8 TERM="${TERM:-dumb}" FLAP_IN_BLENDER_ROOT=1 \
            PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
            /bin/sh -c "cd \"\$0\" && exec \"\$@\"" "$repo" "$@"
    ' in_root "$ROOT_DIR" "$REPO" "$@"
}

prepare() {
    if [ -f "$STAMP" ] && [ "$(cat "$STAMP")" = "$STAMP_TEXT" ]; then
        return 0
    fi
    need_root
    local started=$SECONDS
    if [ ! -f "$ROOT_DIR/.flap-debootstrap-done" ]; then
        if [ -e "$ROOT_DIR" ]; then
            log "$ROOT_DIR exists but is no root of ours: set FLAP_BLENDER_ROOT or remove it"
            exit 2
        fi
        if ! command -v debootstrap >/dev/null; then
            log "installing debootstrap on the host"
            export DEBIAN_FRONTEND=noninteractive
            apt-get install -y -q debootstrap >/dev/null 2>&1 \
                || { apt-get update -q >/dev/null && apt-get install -y -q debootstrap >/dev/null; }
        fi
        local partial="$ROOT_DIR.partial"
        rm -rf --one-file-system "$partial"
        mkdir -p "$(dirname "$ROOT_DIR")"
        log "debootstrap --variant=minbase $SUITE $partial $MIRROR"
        debootstrap --variant=minbase "$SUITE" "$partial" "$MIRROR" >"$partial.log" 2>&1 \
            || { tail -20 "$partial.log" >&2; exit 1; }
        mv "$partial.log" "$partial/debootstrap.log"
        touch "$partial/.flap-debootstrap-done"
        mv "$partial" "$ROOT_DIR"
        log "debootstrap done in $((SECONDS - started)) s"
    fi
    log "apt-get install ${PACKAGES[*]}"
    in_root /usr/bin/env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends \
        "${PACKAGES[@]}" >"$ROOT_DIR/apt-install.log" 2>&1 \
        || { tail -20 "$ROOT_DIR/apt-install.log" >&2; exit 1; }
    in_root apt-get clean
    # Blender lists mounted file systems from /etc/mtab, which minbase does not make.
    ln -sfn /proc/self/mounts "$ROOT_DIR/etc/mtab"
    in_root blender --version 2>/dev/null | head -1 >&2
    printf '%s\n' "$STAMP_TEXT" >"$STAMP"
    log "root ready in $((SECONDS - started)) s: $ROOT_DIR"
}

case "${1:-}" in
    prepare) prepare ;;
    run)
        shift
        [ $# -gt 0 ] || { log "run: no command"; exit 2; }
        prepare
        need_root
        in_root "$@"
        ;;
    path) printf '%s\n' "$ROOT_DIR" ;;
    ready) [ -f "$STAMP" ] && [ "$(cat "$STAMP")" = "$STAMP_TEXT" ] ;;
    *)
        sed -n '2,18p' "$0" | sed 's/^# \{0,1\}//' >&2
        exit 2
        ;;
esac
