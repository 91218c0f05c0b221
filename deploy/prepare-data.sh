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
# The atlases' colour tables (.lut) and names (.nii.txt) sit beside them, where a scene finds them
# (docs/scene-format.md, "Label tables").
for f in ch2.nii.gz ch2bet.nii.gz brodmann.nii.gz brodmann.nii.lut aal.nii.gz aal.nii.lut \
         aal.nii.txt; do
  [[ -f "$MRICRON/$f" ]] || { echo "prepare-data: $MRICRON/$f missing (is mricron-data installed?)" >&2; exit 1; }
  ln -sfn "$MRICRON/$f" "$OUT/$f"
done
[[ -f "$INV3" ]] || { echo "prepare-data: $INV3 missing (is invesalius-examples installed?)" >&2; exit 1; }
ln -sfn "$INV3" "$OUT/Cranium.inv3"

# Synthetic phantoms (the user-study scenes, Shepp-Logan, slab, sphere) for scene files, tests and
# benchmarks: data/phantoms/<name>.nii.gz, written by the phantom tool of the newest build. They
# are deterministic, so a file is rewritten only when the tool is newer than it.
PHANTOMS="$ROOT/data/phantoms"
TOOL=""
for candidate in "$ROOT/build/${LENSROOM_PRESET:-release}/bin/lensroom-phantom" "$ROOT"/build/*/bin/lensroom-phantom; do
  if [[ -x "$candidate" ]]; then TOOL="$candidate"; break; fi
done
if [[ -z "$TOOL" ]]; then
  echo "prepare-data: no lensroom-phantom built yet: phantoms skipped (./lensroom build, then rerun)" >&2
  exit 0
fi
mkdir -p "$PHANTOMS"
for name in $("$TOOL" --list); do
  out="$PHANTOMS/$name.nii.gz"
  if [[ ! -s "$out" || "$TOOL" -nt "$out" ]]; then
    "$TOOL" "$name" --out "$out" >/dev/null
  fi
done

# The stress suite's generated volumes beside its cases (tests/stress/generated/, git-ignored), so
# that every scene file there renders as given (the tests generate their own copies).
STRESS="$ROOT/tests/stress/generated"
if [[ ! -f "$STRESS/.written" || "$TOOL" -nt "$STRESS/.written" ]]; then
  "$TOOL" --stress-dir "$STRESS" >/dev/null
  touch "$STRESS/.written"
fi
