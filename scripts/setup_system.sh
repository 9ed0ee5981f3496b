#!/usr/bin/env bash
# Install the one system library Open3D needs (libusb-1.0) when `import open3d` fails for
# lack of it and apt is available. Usage: setup_system.sh PYTHON
set -euo pipefail
python=${1:-python3}
if "$python" -c "import open3d" 2>/dev/null; then
  exit 0
fi
err=$("$python" -c "import open3d" 2>&1 || true)
if [[ "$err" != *libusb* ]]; then
  echo "error: open3d does not import: $err" >&2
  exit 1
fi
if ! command -v apt-get >/dev/null 2>&1; then
  echo "error: open3d needs libusb-1.0; install it with your system's package manager" >&2
  exit 1
fi
sudo=""
if [[ $(id -u) -ne 0 ]]; then sudo="sudo"; fi
echo "==> installing libusb-1.0-0 for open3d (apt-get)"
$sudo apt-get install -y -q libusb-1.0-0 >/dev/null 2>&1 \
  || { $sudo apt-get update -q >/dev/null && $sudo apt-get install -y -q libusb-1.0-0 >/dev/null; }
"$python" -c "import open3d" || { echo "error: open3d still does not import" >&2; exit 1; }
