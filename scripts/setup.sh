#!/usr/bin/env bash
# Idempotent set-up on a fresh machine: system packages, then the virtual environment at .venv.
set -euo pipefail
cd "$(dirname "$0")/.."

# System packages: photographic ground textures (GPL, installed, never copied into the repo) and
# Mesa's EGL for the faster renderer (both optional at run time: alignav falls back to procedural
# textures and TinyRenderer), redis-server for the multi-machine job queue and its test, postgresql
# (the tests start a throwaway server of their own: the multi-machine metadata DB), and Debian's
# chromium, the real browser the UI tests drive through Playwright (no browser download).
need=()
for pkg in extremetuxracer-data libegl1 libgl1-mesa-dri redis-server postgresql chromium; do
  dpkg -s "$pkg" >/dev/null 2>&1 || need+=("$pkg")
done
if [ ${#need[@]} -gt 0 ]; then
  if [ "$(id -u)" = 0 ]; then
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need[@]}" >/dev/null \
      || echo "setup: could not install ${need[*]}; continuing with fallbacks" >&2
  else
    echo "setup: not root, skipping system packages ${need[*]} (fallbacks will be used)" >&2
  fi
fi

# Python environment. torch==2.13.0 is pinned in pyproject.toml (the CPU build pip finds on this disk).
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
stamp=.venv/.alignav-installed
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
  .venv/bin/pip install -q -e '.[all,test]'
  touch "$stamp"
fi
