#!/usr/bin/env bash
# Install the Debian packages the project needs: headless MuJoCo rendering (EGL/Mesa, OSMesa), headless Chromium for the viewer test.
# Usage: scripts/setup_system.sh pkg [pkg ...]   — installs only what is missing.
set -euo pipefail
missing=()
for pkg in "$@"; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing+=("$pkg")
done
[ ${#missing[@]} -eq 0 ] && { echo "system packages present: $*"; exit 0; }
echo "installing system packages: ${missing[*]}"
if [ "$(id -u)" -eq 0 ]; then
  as_root=()
elif command -v sudo >/dev/null; then
  as_root=(sudo)
else
  echo "error: missing Debian packages ${missing[*]}; install them as root: apt-get install ${missing[*]}" >&2
  exit 1
fi
# apt and dpkg narrate every package (unpacking, setting up, triggers): kept in a log, shown only if they fail
log=$(mktemp)
trap 'rm -f "$log"' EXIT
if ! { "${as_root[@]}" apt-get update -qq && "${as_root[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}"; } >"$log" 2>&1; then
  cat "$log" >&2
  echo "error: apt-get could not install ${missing[*]} (its output is above)" >&2
  exit 1
fi
echo "installed system packages: ${missing[*]}"
