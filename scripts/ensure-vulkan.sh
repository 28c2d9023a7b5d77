#!/usr/bin/env bash
# Make sure Mesa's Vulkan driver (lavapipe, a software rasteriser) and the Vulkan loader are
# present, for pygfx (wgpu) rendering headless.
set -euo pipefail
if ldconfig -p 2>/dev/null | grep -q 'libvulkan.so.1' \
   && ls /usr/share/vulkan/icd.d/lvp_icd*.json >/dev/null 2>&1; then
  exit 0
fi
PKGS="libvulkan1 mesa-vulkan-drivers"
echo "lightamp: Mesa's Vulkan driver not found; installing $PKGS ..." >&2
APT="apt-get -o DPkg::Lock::Timeout=600"
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  $APT update -q && DEBIAN_FRONTEND=noninteractive $APT install -y -q $PKGS
elif command -v sudo >/dev/null && command -v apt-get >/dev/null; then
  sudo $APT update -q && sudo DEBIAN_FRONTEND=noninteractive $APT install -y -q $PKGS
else
  echo "lightamp: please install Mesa's Vulkan driver (Debian/Ubuntu: $PKGS)" >&2
  exit 1
fi
