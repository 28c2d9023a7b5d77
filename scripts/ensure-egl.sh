#!/usr/bin/env bash
# Make sure Mesa's EGL (with the llvmpipe software rasteriser) is present for headless OpenGL.
set -euo pipefail
if ldconfig -p 2>/dev/null | grep -q 'libEGL_mesa.so' && ldconfig -p | grep -q 'libGL.so.1'; then
  exit 0
fi
echo "lightamp: Mesa EGL not found; installing libegl1 libegl-mesa0 libgl1-mesa-dri libgl1 ..." >&2
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q \
    libegl1 libegl-mesa0 libgl1-mesa-dri libgl1 libgles2
elif command -v sudo >/dev/null && command -v apt-get >/dev/null; then
  sudo apt-get update -q && sudo DEBIAN_FRONTEND=noninteractive apt-get install -y -q \
    libegl1 libegl-mesa0 libgl1-mesa-dri libgl1 libgles2
else
  echo "lightamp: please install Mesa's EGL (Debian/Ubuntu: libegl1 libegl-mesa0 libgl1-mesa-dri)" >&2
  exit 1
fi
