#!/usr/bin/env bash
# Install the HDDPG policy server on a robot computer from this unpacked deploy tarball.
#   sudo ./install.sh [--public-key PEM] [--tls] ROBOT_ADDRESS [PREFIX]   e.g. sudo ./install.sh 192.168.1.20
#   --public-key PEM  serve only bundles signed by this ed25519 key (copied to PREFIX/trusted_key.pem)
#   --tls             connect over mutual TLS (zenoh-client-tls.json5); certificates in PREFIX/certs
# First `hddpg deploy check` verifies the tarball (and the bundle's signature) in a throw-away
# venv: nothing is installed unless it passes. Then: the serving extra into PREFIX/venv
# (onnxruntime, numpy, zenoh, cryptography; no torch, no mujoco), the bundle and configs, the
# system user 'hddpg' and the hardened systemd unit.
set -euo pipefail
umask 022
public_key=
client_config=zenoh-client.json5
while [ $# -gt 0 ]; do
  case $1 in
    --public-key) public_key=$(realpath "${2:?--public-key needs a PEM file}"); shift 2 ;;
    --tls) client_config=zenoh-client-tls.json5; shift ;;
    *) break ;;
  esac
done
robot=${1:?usage: install.sh [--public-key PEM] [--tls] ROBOT_ADDRESS [PREFIX]}
prefix=${2:-/opt/hddpg}
here=$(cd "$(dirname "$0")" && pwd)
user=hddpg
wheel=$(ls "$here"/wheels/hddpg_tb3-*.whl)

# 1. check, installing nothing: the packages are downloaded once, into the staging folder
staging=$(mktemp -d)
trap 'rm -rf "$staging"' EXIT
python3 -m venv "$staging/venv"
"$staging/venv/bin/pip" download --quiet --dest "$staging/wheels" "$wheel[serve]"
"$staging/venv/bin/pip" install --quiet --no-index --find-links "$staging/wheels" "$wheel[serve]"
"$staging/venv/bin/hddpg" deploy check "$here" ${public_key:+--public-key "$public_key"} >/dev/null

# 2. install
mkdir -p "$prefix"
python3 -m venv --clear "$prefix/venv"
"$prefix/venv/bin/pip" install --quiet --no-index --find-links "$staging/wheels" "$wheel[serve]"
rm -rf "$prefix/bundle.new"
cp -r "$here/bundle" "$prefix/bundle.new"
rm -rf "$prefix/bundle"
mv "$prefix/bundle.new" "$prefix/bundle"
cp "$here/serve.yaml" "$prefix/serve.yaml"
if [ -n "$public_key" ]; then
  cp "$public_key" "$prefix/trusted_key.pem"
  sed -i "s|^trusted_key:.*|trusted_key: $prefix/trusted_key.pem|" "$prefix/serve.yaml"
fi
[ -f "$prefix/serve.env" ] || cp "$here/serve.env" "$prefix/serve.env"
sed "s|@ROBOT@|$robot|g; s|@PREFIX@|$prefix|g" "$here/$client_config" > "$prefix/zenoh-client.json5"
id -u "$user" >/dev/null 2>&1 ||
  useradd --system --user-group --no-create-home --home-dir /nonexistent --shell /usr/sbin/nologin "$user"
if [ -d "$prefix/certs" ]; then
  chown -R "root:$user" "$prefix/certs" && chmod 0750 "$prefix/certs" && chmod 0640 "$prefix/certs"/*
fi
if command -v systemctl >/dev/null; then
  sed "s|@PREFIX@|$prefix|g; s|@USER@|$user|g" "$here/hddpg-policy.service" \
    > /etc/systemd/system/hddpg-policy.service
  systemctl daemon-reload
  echo "installed; start with: sudo systemctl enable --now hddpg-policy"
else
  echo "installed in $prefix (no systemd here: run $prefix/venv/bin/hddpg serve ... by hand as $user)"
fi
