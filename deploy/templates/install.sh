#!/usr/bin/env bash
# Install the HDDPG policy server on a robot computer from this unpacked deploy tarball.
#   sudo ./install.sh ROBOT_ADDRESS [PREFIX]      e.g. sudo ./install.sh 192.168.1.20
# Uses only the serving extra: onnxruntime, numpy, zenoh; no torch, no mujoco.
set -euo pipefail
robot=${1:?usage: install.sh ROBOT_ADDRESS [PREFIX]}
prefix=${2:-/opt/hddpg}
here=$(cd "$(dirname "$0")" && pwd)
user=${SUDO_USER:-$(id -un)}

mkdir -p "$prefix"
python3 -m venv "$prefix/venv"
"$prefix/venv/bin/pip" install --quiet --upgrade pip
"$prefix/venv/bin/pip" install --quiet "$(ls "$here"/wheels/hddpg_tb3-*.whl)[serve]"
rm -rf "$prefix/bundle"
cp -r "$here/bundle" "$prefix/bundle"
cp "$here/serve.yaml" "$prefix/serve.yaml"
[ -f "$prefix/serve.env" ] || cp "$here/serve.env" "$prefix/serve.env"
sed "s|@ROBOT@|$robot|g" "$here/zenoh-client.json5" > "$prefix/zenoh-client.json5"
"$prefix/venv/bin/hddpg" deploy check "$here" >/dev/null
if command -v systemctl >/dev/null; then
  sed "s|@PREFIX@|$prefix|g; s|@USER@|$user|g" "$here/hddpg-policy.service" \
    > /etc/systemd/system/hddpg-policy.service
  systemctl daemon-reload
  echo "installed; start with: sudo systemctl enable --now hddpg-policy"
else
  echo "installed in $prefix (no systemd here: run $prefix/venv/bin/hddpg serve ... by hand)"
fi
