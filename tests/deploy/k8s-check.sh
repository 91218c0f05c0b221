#!/usr/bin/env bash
# The deploy kit's Kubernetes manifests, checked as far as a machine without a cluster can:
# new-case.sh writes an overlay, `kubectl kustomize` builds it (kustomization, generators and
# patches), and the objects it yields are checked against each other (names, selectors, ports,
# probes, the GPU, the secret and the ingress path). Not checked here: the API server's own
# schema validation (`kubectl apply --dry-run=client` needs a cluster's API discovery).
# Exit 77 (skipped) without kubectl.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
command -v kubectl >/dev/null || { echo "kubectl not found: skipped"; exit 77; }
dir="$(mktemp -d)"
trap 'rm -rf "$dir"' EXIT
"$root/deploy/k8s/new-case.sh" case-17 "$root/deploy/k8s/case.example.json" lensroom.test "$dir"
if "$root/deploy/k8s/new-case.sh" 'Case_17' "$root/deploy/k8s/case.example.json" x "$dir" 2>/dev/null; then
  echo "new-case.sh accepted a bad case name" >&2; exit 1
fi
kubectl kustomize "$dir/case-17" > "$dir/all.yaml"
/usr/bin/python3 - "$dir/all.yaml" <<'PY'
import sys, yaml
objs = {o["kind"]: o for o in yaml.safe_load_all(open(sys.argv[1])) if o}
def fail(why):
    sys.exit("k8s: " + why)
for kind in ("Deployment", "Service", "PersistentVolumeClaim", "Ingress", "Secret"):
    if kind not in objs: fail(f"no {kind}")
    if not objs[kind]["metadata"]["name"].startswith("case-17-"): fail(f"{kind} not named case-17-...")
    if objs[kind]["metadata"]["labels"].get("lensroom/case") != "case-17": fail(f"{kind} lacks the case label")
d, svc, ing, pvc, sec = (objs[k] for k in ("Deployment", "Service", "Ingress", "PersistentVolumeClaim", "Secret"))
spec = d["spec"]["template"]["spec"]
c = spec["containers"][0]
if d["spec"]["replicas"] != 1 or d["spec"]["strategy"]["type"] != "Recreate": fail("one pod per journal")
labels = d["spec"]["template"]["metadata"]["labels"]
if any(labels.get(k) != v for k, v in d["spec"]["selector"]["matchLabels"].items()): fail("the deployment's selector misses its pods")
if any(labels.get(k) != v for k, v in svc["spec"]["selector"].items()): fail("the service's selector misses the pods")
ports = {p["name"]: p["containerPort"] for p in c["ports"]}
if ports.get("http") != 8610: fail("the container port")
if svc["spec"]["ports"][0]["targetPort"] != "http": fail("the service's target port")
probes = {k: c[k]["httpGet"] for k in ("startupProbe", "livenessProbe", "readinessProbe")}
if probes["readinessProbe"]["path"] != "/readyz" or probes["livenessProbe"]["path"] != "/healthz": fail("probe paths")
if any(p["port"] != "http" for p in probes.values()): fail("probe ports")
if str(c["resources"]["limits"].get("nvidia.com/gpu")) != "1": fail("no GPU")
vols = {v["name"]: v for v in spec["volumes"]}
if vols["config"]["secret"]["secretName"] != sec["metadata"]["name"]: fail("the config secret is not the generated one")
if vols["state"]["persistentVolumeClaim"]["claimName"] != pvc["metadata"]["name"]: fail("the state volume is not the case's claim")
if "case.json" not in sec["data"]: fail("the secret lacks case.json")
mounts = {m["name"]: m["mountPath"] for m in c["volumeMounts"]}
if mounts.get("state") != "/var/lib/lensroom" or mounts.get("config") != "/etc/lensroom": fail("mount paths")
if c["args"] != ["--config", "/etc/lensroom/case.json"]: fail("args")
sc = c["securityContext"]
if sc.get("allowPrivilegeEscalation") is not False or sc.get("readOnlyRootFilesystem") is not True: fail("container security")
if spec["securityContext"].get("runAsNonRoot") is not True: fail("runAsNonRoot")
rule = ing["spec"]["rules"][0]
if rule["host"] != "lensroom.test" or ing["spec"]["tls"][0]["hosts"] != ["lensroom.test"]: fail("ingress host")
path = rule["http"]["paths"][0]
if path["path"] != "/case/case-17(/|$)(.*)": fail("ingress path " + path["path"])
if path["backend"]["service"]["name"] != svc["metadata"]["name"]: fail("the ingress's backend is not the case's service")
ann = ing["metadata"]["annotations"]
if int(ann["nginx.ingress.kubernetes.io/proxy-read-timeout"]) < 3600: fail("socket timeout")
print("k8s: case-17 builds, and its objects agree:", ", ".join(sorted(objs)))
PY
