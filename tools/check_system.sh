#!/usr/bin/env bash
# Checks for the system libraries cablekit's renderer needs and installs them when possible.
set -euo pipefail
packages="libegl1 libgl1 libgl1-mesa-dri libgles2"
missing=0
for lib in libEGL.so.1 libGL.so.1; do
  ldconfig -p | grep -q "$lib" || missing=1
done
[ -e /usr/lib/x86_64-linux-gnu/dri ] || [ -e /usr/lib/aarch64-linux-gnu/dri ] || missing=1
if [ "$missing" = 0 ]; then
  exit 0
fi
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  echo "cablekit: installing rendering libraries: $packages"
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $packages
else
  echo "cablekit: missing EGL/Mesa rendering libraries; install them with:" >&2
  echo "  sudo apt-get install -y $packages" >&2
  exit 1
fi
