#!/usr/bin/env bash
# Prepares the default datasets under data/ (git-ignored) from Debian's packages, which
# deploy/packages.txt installs: mricron-data (Colin27 head MRI, brain, labels) and
# invesalius-examples (a real head CT). Idempotent and quick when done.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
OUT="$ROOT/data/default"
MRICRON=/usr/share/mricron/templates
INV3=/usr/share/doc/invesalius-examples/examples/Cranium.inv3

mkdir -p "$OUT"
for f in ch2.nii.gz ch2bet.nii.gz brodmann.nii.gz; do
  [[ -f "$MRICRON/$f" ]] || { echo "prepare-data: $MRICRON/$f missing (is mricron-data installed?)" >&2; exit 1; }
  ln -sfn "$MRICRON/$f" "$OUT/$f"
done
[[ -f "$INV3" ]] || { echo "prepare-data: $INV3 missing (is invesalius-examples installed?)" >&2; exit 1; }
ln -sfn "$INV3" "$OUT/Cranium.inv3"
