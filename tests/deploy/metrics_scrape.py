#!/usr/bin/python3
"""A real lensroom-serve as an operator's tools see it: /readyz is 503 while a slow scene loads
and 200 after, and /metrics, scraped while a client moves its lens, parses with the Prometheus
project's own text-format parser (Debian's python3-prometheus-client) and counts what happens.

    tests/deploy/metrics_scrape.py PATH/TO/lensroom-serve PATH/TO/lensroom-phantom
"""
import atexit
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import urllib.error
import urllib.request

import websocket  # python3-websocket
from prometheus_client.parser import text_string_to_metric_families  # python3-prometheus-client

serve, phantom = sys.argv[1], sys.argv[2]
tmp = tempfile.mkdtemp(prefix="lensroom-scrape-")
atexit.register(shutil.rmtree, tmp, True)


def fail(why):
    print("metrics_scrape: " + why, file=sys.stderr)
    sys.exit(1)


# A scene slow to load: six 256^3 compressed volumes (the first two shown, all loaded).
paths = []
for i in range(6):
    p = os.path.join(tmp, f"v{i}.nii.gz")
    subprocess.run([phantom, "shepp-logan", "--size", "256", "-o", p], check=True,
                   stdout=subprocess.DEVNULL)
    paths.append(p)
scene = {
    "format": "lensroom-scene", "version": 1,
    "datasets": [{"id": f"v{i}", "path": p} for i, p in enumerate(paths)],
    "transfer_functions": {"ct": {"preset": "ct-bone", "dataset": "v0"}},
    "camera": {"projection": "perspective", "eye": [0, -400, 0], "target": [0, 0, 0],
               "up": [0, 0, 1], "fov_y_deg": 30},
    "viewport": {"width": 64, "height": 64},
    "preset": {"name": "focus-context", "context": "v0", "context_tf": "ct", "focus": "v1",
               "focus_tf": "ct"},
}
with open(os.path.join(tmp, "scene.json"), "w") as f:
    json.dump(scene, f)
config = {"listen": {"address": "127.0.0.1", "port": 0},
          "users": [{"id": "rad", "role": "radiologist", "token": "scrape-token-radiologist"}],
          "scene": os.path.join(tmp, "scene.json"), "renderer": "cpu",
          "frames": {"render_threads": 1, "refine_delay_ms": 50}}
with open(os.path.join(tmp, "config.json"), "w") as f:
    json.dump(config, f)

proc = subprocess.Popen([serve, "--config", os.path.join(tmp, "config.json")],
                        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1)
lines = []
port = None
for line in proc.stdout:
    lines.append(line)
    m = re.match(r"starting on port (\d+)", line)
    if m:
        port = int(m.group(1))
        break
if port is None:
    fail("no 'starting on port' line:\n" + "".join(lines))
threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True).start()
atexit.register(lambda: proc.poll() is None and proc.kill())


def get(path):
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}{path}", timeout=5) as r:
            return r.status, r.read().decode()
    except urllib.error.HTTPError as e:
        return e.code, e.read().decode()
    except (urllib.error.URLError, ConnectionError):
        return None, ""  # the moment the server proper takes the port over


# /readyz: not ready while the volumes load, then ready.
seen = []
deadline = time.time() + 300
while time.time() < deadline:
    status, body = get("/readyz")
    if status is not None and (not seen or seen[-1][0] != status):
        seen.append((status, body.strip()))
    if status == 200:
        break
    time.sleep(0.02)
if not seen or seen[-1][0] != 200:
    fail(f"never ready: {seen}\n" + "".join(lines))
loading = [b for s, b in seen if s == 503]
if not any(b.startswith("not ready: loading dataset") for b in loading):
    fail(f"/readyz never said it was loading: {seen}")
if get("/healthz") != (200, "ok\n"):
    fail("healthz")

# A client moving its lens while /metrics is scraped.
ws = websocket.create_connection(f"ws://127.0.0.1:{port}/", subprotocols=["lensroom.v1"],
                                 timeout=30)
ws.send(json.dumps({"type": "hello", "protocol": 1, "token": "scrape-token-radiologist"}))
ws.send(json.dumps({"type": "viewport", "view": "self", "width": 64, "height": 64}))
ws.send(json.dumps({"type": "subscribe", "views": ["self"]}))
stop = threading.Event()
frames = [0]


def move():
    i = 0
    while not stop.is_set():
        ws.send(json.dumps({"type": "lens_nudge", "translate_mm": [0.5 if i % 40 < 20 else -0.5, 0, 0],
                            "seq": i}))
        i += 1
        time.sleep(0.05)


def read():
    while not stop.is_set():
        try:
            op, data = ws.recv_data()
        except Exception:
            return
        if op == websocket.ABNF.OPCODE_BINARY:
            frames[0] += 1


threads = [threading.Thread(target=move), threading.Thread(target=read)]
for t in threads:
    t.start()


def scrape():
    status, text = get("/metrics")
    if status != 200:
        fail(f"/metrics answered {status}")
    return {f.name: f for f in text_string_to_metric_families(text)}


def total(families, name, **labels):
    return sum(s.value for s in families[name].samples
               if s.name == name + "_total" and all(s.labels.get(k) == v for k, v in labels.items()))


time.sleep(2)
first = scrape()
time.sleep(3)
last = scrape()
stop.set()
ws.close()
for t in threads:
    t.join()

for name in ("lensroom_connections", "lensroom_users_connected", "lensroom_frames_rendered",
             "lensroom_frames_sent", "lensroom_render_seconds", "lensroom_refusals",
             "lensroom_resident_memory_bytes", "lensroom_ready", "lensroom_inputs"):
    if name not in last:
        fail(f"no metric family {name}: {sorted(last)}")
if last["lensroom_connections"].type != "gauge" or last["lensroom_frames_sent"].type != "counter":
    fail("types")
if last["lensroom_render_seconds"].type != "histogram":
    fail("render_seconds is not a histogram")
sent0, sent1 = total(first, "lensroom_frames_sent"), total(last, "lensroom_frames_sent")
if not sent1 > sent0 > 0:
    fail(f"frames sent did not grow while the lens moved: {sent0} -> {sent1}")
nudges = total(last, "lensroom_inputs", type="lens_nudge")
if nudges < 20:
    fail(f"only {nudges} nudges counted")
users = {s.labels["role"]: s.value for s in last["lensroom_users_connected"].samples}
if users.get("radiologist") != 1:
    fail(f"users connected: {users}")
buckets = [s for s in last["lensroom_render_seconds"].samples if s.name.endswith("_bucket")]
count = [s for s in last["lensroom_render_seconds"].samples if s.name.endswith("_count")]
if not buckets or not count:
    fail("no histogram samples")
for c in count:
    inf = [b.value for b in buckets if b.labels["le"] == "+Inf" and b.labels["quality"] == c.labels["quality"]]
    if inf != [c.value]:
        fail(f"+Inf bucket {inf} is not the count {c.value}")
if [s.value for s in last["lensroom_ready"].samples] != [1.0]:
    fail("not ready in /metrics")
if frames[0] == 0:
    fail("the client got no frames")

proc.send_signal(signal.SIGTERM)
if proc.wait(timeout=60) != 0:
    fail(f"exit status {proc.returncode}")
print(f"metrics_scrape: /readyz went {[s for s, _ in seen]} ({loading[0]!r} first); "
      f"frames sent {sent0:.0f} -> {sent1:.0f} while moving, {nudges:.0f} nudges; "
      f"{len(last)} metric families parsed")
