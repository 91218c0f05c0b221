#!/usr/bin/env bash
# A Kubernetes overlay for one case (deploy/k8s/README.md):
#   deploy/k8s/new-case.sh CASE CONFIG.json [HOST] [OUT_DIR]
# writes OUT_DIR/CASE/ (default deploy/k8s/cases/CASE/): a kustomization on ../../base (or the
# base beside this script) naming every object CASE-..., labelling it lensroom/case=CASE, with
# the config as a Secret and the ingress at https://HOST/case/CASE/. Apply it with
#   kubectl apply -k OUT_DIR/CASE
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
[[ $# -ge 2 && $# -le 4 ]] || { sed -n '2,8p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//' >&2; exit 2; }
name="$1"; config="$2"; host="${3:-lensroom.hospital.example}"; out="${4:-$here/cases}"
[[ "$name" =~ ^[a-z0-9]([a-z0-9-]{0,38}[a-z0-9])?$ ]] || {
  echo "new-case: '$name' is not a case name (lower-case letters, digits and '-', at most 40)" >&2; exit 2; }
[[ "$host" =~ ^[A-Za-z0-9.-]+$ ]] || { echo "new-case: bad host '$host'" >&2; exit 2; }
[[ -f "$config" ]] || { echo "new-case: no config file $config" >&2; exit 2; }
dir="$out/$name"
mkdir -p "$dir"
cp "$config" "$dir/case.json"
chmod 600 "$dir/case.json"
base="$(realpath --relative-to="$dir" "$here/base")"
cat > "$dir/kustomization.yaml" <<YAML
# Case $name (written by deploy/k8s/new-case.sh).
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - $base
namePrefix: $name-
labels:
  - pairs:
      lensroom/case: $name
    includeSelectors: true
secretGenerator:
  - name: lensroom-config
    files:
      - case.json
patches:
  - target:
      kind: Ingress
      name: lensroom
    patch: |-
      - op: replace
        path: /spec/rules/0/host
        value: $host
      - op: replace
        path: /spec/tls/0/hosts/0
        value: $host
      - op: replace
        path: /spec/rules/0/http/paths/0/path
        value: /case/$name(/|\$)(.*)
YAML
echo "new-case: wrote $dir (kubectl apply -k $dir)"
