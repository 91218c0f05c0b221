#!/usr/bin/env bash
# The deploy kit's systemd unit, checked with systemd-analyze verify as an instance
# (lensroom@case-17) whose ExecStart is the built lensroom-serve. Any warning fails, not only
# errors: verify reports unknown keys and bad values as warnings and exits 0.
#   tests/deploy/systemd-verify.sh PATH/TO/lensroom-serve
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
serve="$1"
command -v systemd-analyze >/dev/null || { echo "systemd-analyze not found (Debian's systemd)" >&2; exit 1; }
dir="$(mktemp -d)"
trap 'rm -rf "$dir"' EXIT
unit="$dir/lensroom@case-17.service"
sed "s|/usr/local/bin/lensroom-serve|$serve|" "$root/deploy/systemd/lensroom@.service" > "$unit"
grep -q "ExecStart=$serve " "$unit" || { echo "the unit's ExecStart is not /usr/local/bin/lensroom-serve" >&2; exit 1; }
out="$(systemd-analyze verify "$unit" 2>&1)" || { echo "$out" >&2; exit 1; }
if [[ -n "$out" ]]; then echo "$out" >&2; exit 1; fi
# The sandboxing the unit promises is there.
for key in NoNewPrivileges=yes ProtectSystem=strict PrivateTmp=yes ProtectHome=yes \
           CapabilityBoundingSet= DevicePolicy=closed "DeviceAllow=char-drm rw" User=lensroom \
           StateDirectory=lensroom/%i; do
  grep -qx "$key" "$unit" || { echo "the unit lacks $key" >&2; exit 1; }
done
echo "lensroom@case-17.service: systemd-analyze verify found nothing"
