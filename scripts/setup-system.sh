#!/usr/bin/env bash
# System libraries for offscreen rendering (MuJoCo through EGL, OSMesa as a fallback); with
# --browser also headless Chromium (the HTML tests).
# Installs only what is missing, and only when running as root with apt-get available.
set -u
need=()
have_lib() { ldconfig -p 2>/dev/null | grep -q "$1"; }
have_lib libEGL.so.1 || need+=(libegl1)
have_lib libEGL_mesa.so.0 || need+=(libegl-mesa0)
[ -e /usr/lib/x86_64-linux-gnu/dri/swrast_dri.so ] || ls /usr/lib/*/dri/*swrast* >/dev/null 2>&1 || need+=(libgl1-mesa-dri)
have_lib libOSMesa.so || need+=(libosmesa6)
have_lib libGL.so.1 || need+=(libgl1)
# --browser: headless Chromium too, for the tests of the HTML report and the run viewer
for arg in "$@"; do
  [ "$arg" = "--browser" ] && { command -v chromium >/dev/null || need+=(chromium); }
done
if [ ${#need[@]} -eq 0 ]; then
  exit 0
fi
if [ "$(id -u)" != "0" ] || ! command -v apt-get >/dev/null; then
  echo "palop: missing system libraries for offscreen rendering: ${need[*]}" >&2
  echo "palop: install them (Debian: sudo apt-get install ${need[*]}); rendering (and browser) tests will be skipped" >&2
  exit 0
fi
echo "palop: installing ${need[*]}"
export DEBIAN_FRONTEND=noninteractive
timeout 600 apt-get update -qq >/dev/null && timeout 900 apt-get install -y -qq --no-install-recommends "${need[@]}" >/dev/null \
  || echo "palop: apt-get install ${need[*]} failed; rendering tests will be skipped" >&2
exit 0
