#!/usr/bin/env bash
# Debian packages the tests and headless rendering need: Mesa EGL for MuJoCo, Chromium for the board test,
# and FFmpeg 5's shared libraries (Debian 12) that torchcodec's libtorchcodec_core5.so links against
# (`ldd .../torchcodec/libtorchcodec_core5.so`); without them lerobot prints a long torchcodec traceback
# before it falls back to PyAV (h2r-bench itself decodes with PyAV and never needs them).
set -euo pipefail
need=()
command -v chromium >/dev/null 2>&1 || need+=(chromium)
ldconfig -p | grep -q libEGL.so.1 || need+=(libegl1 libgl1)
ldconfig -p | grep -q libavutil.so.57 || need+=(libavutil57 libavcodec59 libavformat59 libavdevice59 libavfilter8 \
                                                libswscale6 libswresample4)
[ ${#need[@]} -eq 0 ] && exit 0
if [ "$(id -u)" -ne 0 ]; then
  echo "missing Debian packages: ${need[*]} (run: sudo apt-get install -y ${need[*]})" >&2
  exit 1
fi
apt-get update -qq
DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${need[@]}"
