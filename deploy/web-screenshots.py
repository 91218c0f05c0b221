#!/usr/bin/python3
"""The README's screenshots of the browser viewer: a real lensroom-serve on the default scene and
Debian's headless chromium, driven over its DevTools pipe (standard library only).

    deploy/web-screenshots.py [--bin build/release/bin] [--out docs/images]

Writes browser-viewer.png (the radiologist's view with the HUD and the depth tool) and
browser-room.png (the meeting-room screen: the bird's-eye view with the lens outlines and a tile
per user)."""
import argparse
import base64
import json
import os
import re
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


class Chromium:
    def __init__(self, profile):
        to_r, self.to_w = os.pipe()
        self.from_r, from_w = os.pipe()

        def child():
            os.dup2(to_r, 3)
            os.dup2(from_w, 4)

        args = ["/usr/bin/chromium", "--headless", "--remote-debugging-pipe",
                f"--user-data-dir={profile}", "--no-first-run", "--disable-gpu",
                "--disable-extensions", "--force-device-scale-factor=1", "about:blank"]
        if os.geteuid() == 0:
            args.insert(1, "--no-sandbox")
        self.proc = subprocess.Popen(args, preexec_fn=child, pass_fds=(3, 4),
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(to_r)
        os.close(from_w)
        self.buf = b""
        self.next_id = 0

    def call(self, method, params=None, session=None):
        self.next_id += 1
        msg = {"id": self.next_id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self.to_w, json.dumps(msg).encode() + b"\0")
        while True:
            while b"\0" not in self.buf:
                chunk = os.read(self.from_r, 1 << 20)
                if not chunk:
                    raise RuntimeError("chromium exited")
                self.buf += chunk
            raw, self.buf = self.buf.split(b"\0", 1)
            reply = json.loads(raw)
            if reply.get("id") == self.next_id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})

    def open(self, url, width, height):
        # A window each: a page in a background tab gets no animation frames, so it draws nothing.
        target = self.call("Target.createTarget", {"url": "about:blank", "newWindow": True})["targetId"]
        s = self.call("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        self.call("Emulation.setDeviceMetricsOverride",
                  {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False}, s)
        self.call("Page.navigate", {"url": url}, s)
        return s

    def eval(self, session, expr):
        r = self.call("Runtime.evaluate", {"expression": expr, "returnByValue": True,
                                           "awaitPromise": True}, session)
        return None if "exceptionDetails" in r else r["result"].get("value")

    def wait(self, session, expr, timeout_s):
        self.call("Page.bringToFront", {}, session)
        end = time.time() + timeout_s
        while time.time() < end:
            if self.eval(session, f"!!({expr})"):
                return True
            time.sleep(0.2)
        return False

    def shot(self, session, path):
        self.call("Page.bringToFront", {}, session)
        data = self.call("Page.captureScreenshot", {"format": "png"}, session)["data"]
        with open(path, "wb") as f:
            f.write(base64.b64decode(data))
        print(f"wrote {path}")

    def close(self):
        self.proc.kill()
        self.proc.wait()


def settled(view):
    return (f"(() => {{ const v = window.lensroom; const f = v && v.session.frameOf('{view}');"
            f" return f && (f.header.flags & 1) && !(f.header.flags & 4) && v.shownCount === f.count; }})()")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bin", default=os.path.join(ROOT, "build/release/bin"))
    ap.add_argument("--out", default=os.path.join(ROOT, "docs/images"))
    ap.add_argument("--timeout", type=float, default=300, help="seconds to wait for each frame")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix="lensroom-shots-")
    users = [("rad", "Dr. Radiologist", "radiologist"), ("sur", "Dr. Surgeon", "surgeon"),
             ("screen", "Meeting room", "observer")]
    tokens = {u: f"screenshot-token-{u}-0000" for u, _, _ in users}
    cfg = {"listen": {"address": "127.0.0.1", "port": 0},
           "users": [{"id": u, "name": n, "role": r, "token": tokens[u]} for u, n, r in users],
           "shader_cache_dir": os.path.join(tmp, "shader-cache")}
    with open(os.path.join(tmp, "config.json"), "w") as f:
        json.dump(cfg, f)
    log = open(os.path.join(tmp, "server.log"), "w+")
    server = subprocess.Popen([os.path.join(a.bin, "lensroom-serve"), "--config",
                               os.path.join(tmp, "config.json"), "--scene",
                               os.path.join(ROOT, "scenes/default.json")],
                              stdout=log, stderr=subprocess.STDOUT)
    browser = None
    try:
        port = None
        for _ in range(600):
            log.seek(0)
            m = re.search(r"ws://127\.0\.0\.1:(\d+)/", log.read())
            if m:
                port = int(m.group(1))
                break
            if server.poll() is not None:
                sys.exit("lensroom-serve ended: see " + log.name)
            time.sleep(0.2)
        base = f"http://127.0.0.1:{port}/"
        browser = Chromium(os.path.join(tmp, "profile"))
        rad = browser.open(base + "#token=" + tokens["rad"], 640, 480)
        sur = browser.open(base + "#token=" + tokens["sur"], 480, 360)
        if not browser.wait(rad, settled("self"), a.timeout):
            sys.exit("no full-quality frame of the radiologist's view")
        browser.wait(sur, settled("self"), a.timeout)
        # The surgeon drags its lens aside, so that the bird's-eye view shows two lenses.
        for kind, x, buttons in [("mousePressed", 240, 1)] + \
                [("mouseMoved", 240 - 8 * i, 1) for i in range(1, 11)] + [("mouseReleased", 160, 0)]:
            browser.call("Input.dispatchMouseEvent", {"type": kind, "x": x, "y": 200, "button": "left",
                                                      "buttons": buttons, "clickCount": 1}, sur)
            time.sleep(0.05)
        browser.wait(sur, settled("self"), a.timeout)
        browser.shot(rad, os.path.join(a.out, "browser-viewer.png"))
        room = browser.open(base + "#room=1&token=" + tokens["screen"], 960, 540)
        ok = browser.wait(room, settled("birdseye") + " && window.lensroom.tiles.size === 2 && "
                          "[...window.lensroom.tiles.values()].every((t) => t.count >= 0)", a.timeout)
        if not ok:
            sys.exit("the room screen did not fill")
        time.sleep(1)
        browser.shot(room, os.path.join(a.out, "browser-room.png"))
    finally:
        if browser:
            browser.close()
        server.terminate()
        server.wait()


if __name__ == "__main__":
    main()
