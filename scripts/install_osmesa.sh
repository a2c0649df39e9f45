#!/usr/bin/env bash
# Best effort: install OSMesa (software OpenGL) so MuJoCo can render RGB-D frames without a GPU
# (HandNet data, `hrc intent record --render`). Without it the rendering tests skip with a reason.
set -u
if ldconfig -p 2>/dev/null | grep -q libOSMesa; then exit 0; fi
if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null 2>&1; then
  echo "installing libosmesa6 for offscreen rendering"
  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libosmesa6) >/dev/null 2>&1 \
    || echo "warning: could not install libosmesa6; rendering tests will be skipped"
else
  echo "note: libosmesa6 not found (install it with your package manager to render RGB-D frames)"
fi
exit 0
