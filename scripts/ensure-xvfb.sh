#!/usr/bin/env bash
# Make sure Xvfb (a virtual X server) and libXtst (XTest, to send it real key and mouse
# events) are present for the window tests (tests/window); installed through apt if missing.
set -euo pipefail
if command -v Xvfb >/dev/null && ldconfig -p 2>/dev/null | grep -q 'libXtst.so.6'; then
  exit 0
fi
PKGS="xvfb libxtst6"
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  echo "lightamp: Xvfb or libXtst not found; installing $PKGS ..." >&2
  apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q $PKGS
elif command -v sudo >/dev/null && command -v apt-get >/dev/null; then
  echo "lightamp: Xvfb or libXtst not found; installing $PKGS (sudo) ..." >&2
  sudo apt-get update -q && sudo DEBIAN_FRONTEND=noninteractive apt-get install -y -q $PKGS
else
  echo "lightamp: Xvfb or libXtst not found; please install them (Debian/Ubuntu: $PKGS;" \
       "Fedora: xorg-x11-server-Xvfb libXtst)" >&2
  exit 1
fi
