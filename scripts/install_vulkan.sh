#!/usr/bin/env bash
# Install a software Vulkan driver (Mesa lavapipe) new enough for SAPIEN 3.
#
# SAPIEN needs the device extension VK_KHR_external_semaphore_fd, which lavapipe
# has from Mesa 24.3 on. Debian 13 ships a new enough Mesa; Debian 12 needs the
# bookworm-backports suite. Idempotent: does nothing when a usable driver exists.
set -euo pipefail

PYTHON="${1:-python3}"

have_usable_vulkan() {
    "$PYTHON" - <<'PY' >/dev/null 2>&1
import sapien
sapien.Scene()
PY
}

if have_usable_vulkan; then
    echo "install_vulkan: a usable Vulkan driver is present"
    exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi

version=$(cut -d. -f1 /etc/debian_version 2>/dev/null || echo unknown)
export DEBIAN_FRONTEND=noninteractive
case "$version" in
  12)
    echo "install_vulkan: Debian 12: installing mesa-vulkan-drivers from bookworm-backports"
    # The backports source takes its mirror URI and keyring from the machine's own
    # Debian source (scripts/apt_backports_source.py), so a local mirror or proxy keeps
    # working. Written only when it is missing or differs; nothing when the machine
    # already has bookworm-backports configured elsewhere.
    src=/etc/apt/sources.list.d/bookworm-backports.sources
    stanza=$(python3 "$(dirname "$0")/apt_backports_source.py" --codename bookworm --target "$src")
    if [ -n "$stanza" ] && [ "$stanza" != "$(cat "$src" 2>/dev/null)" ]; then
        echo "install_vulkan: writing $src:"
        printf '%s\n' "$stanza" | sed 's/^/    /'
        printf '%s\n' "$stanza" | $SUDO tee "$src" >/dev/null
    fi
    $SUDO apt-get update -q
    $SUDO apt-get install -y -q -t bookworm-backports mesa-vulkan-drivers libvulkan1
    ;;
  *)
    echo "install_vulkan: Debian $version: installing the default mesa-vulkan-drivers"
    $SUDO apt-get update -q
    $SUDO apt-get install -y -q mesa-vulkan-drivers libvulkan1
    ;;
esac

if ! have_usable_vulkan; then
    echo "install_vulkan: SAPIEN still finds no rendering device after installing" \
         "mesa-vulkan-drivers (lavapipe, Mesa >= 24.3 needed)" >&2
    exit 1
fi
echo "install_vulkan: Vulkan driver ready"
