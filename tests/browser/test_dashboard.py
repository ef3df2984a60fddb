#!/usr/bin/env python3
"""The dashboard in headless Chromium (Selenium + chromedriver), against a seeded server.

Started by tests/browser/run.sh; by hand:

    python tests/browser/test_dashboard.py --base http://DASHBOARD --api http://REST --grpc GRPC \
        --binary target/release/landmark-registry --frames DEMO_OUT/frames [--out target/browser]

--base is where the browser opens the page (the dev server or the service's own `/`);
--api is the service's REST address, which the test asks for the truth it compares the
page with. The server must start without keys: the test runs with auth off first, then
creates an admin and a viewer key through the API and logs in with each.

Fails on any browser console error except the deliberate ones listed in
EXPECTED_NETWORK (a refused key, a bad request). Saves a screenshot per page to --out, and
also to docs/screenshots/ when UPDATE_SCREENSHOTS=1.
"""

import argparse
import json
import os
import pathlib
import re
import shutil
import subprocess
import sys
import time
import urllib.error
import urllib.request
import uuid

from selenium import webdriver
from selenium.common.exceptions import StaleElementReferenceException, TimeoutException
from selenium.webdriver.chrome.options import Options
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common.by import By
from selenium.webdriver.support.ui import WebDriverWait

ROOT = pathlib.Path(__file__).resolve().parents[2]
CHROME_FLAGS = [
    "--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--disable-dev-shm-usage", "--window-size=1400,1000", "--lang=en-US",
]

# Network errors the page causes on purpose (each a 4xx the browser logs as SEVERE):
# (phase, regex on the log message). Anything else in the log fails the test, CSP
# violations included.
EXPECTED_NETWORK = [
    ("login", r"status of 401"),  # no key / a wrong key: the page asks for one
    ("bad-meta", r"/v1/spatiograms - .*status of 400"),  # the deliberate bad request
]


class Failure(AssertionError):
    pass


def check(cond, message):
    if not cond:
        raise Failure(message)


# ---- the API, for the truth --------------------------------------------------------------

class Api:
    def __init__(self, base):
        self.base = base.rstrip("/")
        self.key = None

    def call(self, method, path, body=None, content_type="application/json", key=None):
        data = None
        headers = {}
        if body is not None:
            data = body if isinstance(body, bytes) else json.dumps(body).encode()
            headers["content-type"] = content_type
        k = key if key is not None else self.key
        if k:
            headers["authorization"] = f"Bearer {k}"
        req = urllib.request.Request(self.base + path, data=data, method=method, headers=headers)
        try:
            with urllib.request.urlopen(req, timeout=120) as r:
                raw = r.read()
                return r.status, (json.loads(raw) if raw else None)
        except urllib.error.HTTPError as e:
            raw = e.read()
            try:
                return e.code, json.loads(raw)
            except ValueError:
                return e.code, raw.decode(errors="replace")

    def ok(self, method, path, body=None, **kw):
        status, j = self.call(method, path, body, **kw)
        check(200 <= status < 300, f"{method} {path}: {status} {j}")
        return j

    def landmarks(self):
        out, cursor = [], None
        while True:
            page = self.ok("GET", "/v1/landmarks?limit=1000" + (f"&cursor={cursor}" if cursor else ""))
            out += page["landmarks"]
            cursor = page["next_cursor"]
            if not cursor:
                return out

    def aspects(self, lid):
        return self.ok("GET", f"/v1/landmarks/{lid}/aspects?limit=1000")["aspects"]

    def multipart(self, path, frame_dir, meta=None):
        meta_bytes = json.dumps(meta).encode() if meta is not None else (frame_dir / "meta.json").read_bytes()
        parts = [("left", "left.png", (frame_dir / "left.png").read_bytes(), "image/png"),
                 ("right", "right.png", (frame_dir / "right.png").read_bytes(), "image/png"),
                 ("meta", "meta.json", meta_bytes, "application/json")]
        boundary = uuid.uuid4().hex
        body = b""
        for name, fname, data, ctype in parts:
            body += (f"--{boundary}\r\ncontent-disposition: form-data; name=\"{name}\"; filename=\"{fname}\"\r\n"
                     f"content-type: {ctype}\r\n\r\n").encode() + data + b"\r\n"
        body += f"--{boundary}--\r\n".encode()
        return self.ok("POST", path, body, content_type=f"multipart/form-data; boundary={boundary}")

    def query_frame(self, frame_dir, k=5):
        built = self.multipart("/v1/spatiograms", frame_dir)
        return self.ok("POST", "/v1/query", {"spatiogram": built["spatiogram"], "k": k})


# ---- the browser ----------------------------------------------------------------------------

class Browser:
    def __init__(self, base, out, update_docs):
        self.base = base.rstrip("/")
        self.out = out
        self.update_docs = update_docs
        self.phase = "anon"
        self.problems = []
        self.profile = pathlib.Path(os.environ.get("TMPDIR", "/tmp")) / f"lr-chrome-{uuid.uuid4().hex[:8]}"
        opts = Options()
        for f in CHROME_FLAGS + [f"--user-data-dir={self.profile}"]:
            opts.add_argument(f)
        if pathlib.Path("/usr/bin/chromium").exists():
            opts.binary_location = "/usr/bin/chromium"
        opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
        driver = shutil.which("chromedriver") or "/usr/bin/chromedriver"
        self.d = webdriver.Chrome(service=Service(driver), options=opts)
        self.d.set_script_timeout(60)

    def quit(self):
        try:
            self.d.quit()
        finally:
            shutil.rmtree(self.profile, ignore_errors=True)

    def open(self, hash_):
        self.d.get(f"{self.base}/#/{hash_}")

    def go(self, hash_):
        """Hash navigation within the loaded page (no reload)."""
        self.d.execute_script("location.hash = arguments[0]", f"#/{hash_}")

    def wait(self, fn, what, timeout=30):
        try:
            # a live page re-renders: an element read just before that is "not yet"
            return WebDriverWait(self.d, timeout, poll_frequency=0.1,
                                 ignored_exceptions=(StaleElementReferenceException,)).until(lambda d: fn())
        except TimeoutException:
            banner = self.banner()
            raise Failure(f"timed out waiting for {what}" + (f"; banner: {banner}" if banner else "")) from None

    def css(self, sel):
        return self.d.find_elements(By.CSS_SELECTOR, sel)

    def one(self, sel, what=None, timeout=30):
        return self.wait(lambda: (self.css(sel) or [None])[0], what or sel, timeout)

    def banner(self):
        return self.d.execute_script("const b = document.getElementById('banner'); return b ? b.innerText : ''").strip()

    def errors_in_banner(self):
        return [e.text for e in self.css("#banner .banner-entry.error")]

    def idle(self):
        """The page finished loading: no aria-busy main."""
        self.wait(lambda: self.d.execute_script("return !document.getElementById('main').hasAttribute('aria-busy')"), "the page to load")

    def images_loaded(self, sel, n):
        return self.wait(lambda: self.d.execute_script(
            "const i = [...document.querySelectorAll(arguments[0])]; return i.length >= arguments[1] && i.every(x => x.complete && x.naturalWidth > 0)",
            sel, n), f"{n} pictures {sel}")

    def console(self):
        """Takes the browser log; console errors other than the expected ones are problems."""
        for e in self.d.get_log("browser"):
            if e["level"] != "SEVERE":
                continue
            msg = e["message"]
            allowed = e.get("source") == "network" and any(
                (ph in ("any", self.phase)) and re.search(rx, msg) for ph, rx in EXPECTED_NETWORK)
            if not allowed:
                self.problems.append(f"[{self.phase}] console {e.get('source', '?')}: {msg}")

    def screenshot(self, name):
        self.console()
        chrome = self.d.execute_script("return window.outerHeight - window.innerHeight")
        h = self.d.execute_script("return Math.max(document.documentElement.scrollHeight, document.body.scrollHeight)")
        self.d.set_window_size(1400, min(max(900, h), 3000) + max(0, chrome))
        self.d.execute_script("window.scrollTo(0, 0)")
        time.sleep(0.3)
        self.out.mkdir(parents=True, exist_ok=True)
        path = self.out / f"{name}.png"
        self.d.save_screenshot(str(path))
        if self.update_docs:
            docs = ROOT / "docs" / "screenshots"
            docs.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(path, docs / f"{name}.png")
        self.d.set_window_size(1400, 1000)
        print(f"  screenshot {path}")


def text(el):
    return el.text.strip()


def step(name):
    print(f"- {name}", flush=True)


# ---- the pages ------------------------------------------------------------------------------

def landmark_rows(b):
    """The table as data, read in one go (the live table may re-render between two reads)."""
    return b.d.execute_script("""return [...document.querySelectorAll('#lm-rows tr.lm-row')].map(r => ({
        id: r.dataset.id, aspects: Number(r.dataset.aspects),
        label: r.querySelector('td.label').innerText.trim(),
        aspectsText: r.querySelector('td.aspects').innerText.trim(),
        robots: [...r.querySelectorAll('td.robots .chip')].map(c => c.innerText.trim()),
        cells: r.querySelectorAll('td').length}))""")


def settled(b):
    """The landmark table is loaded and no reload is pending."""
    b.idle()
    n = b.d.execute_script("return document.getElementById('main').dataset.loaded")
    time.sleep(0.4)
    b.idle()
    return n == b.d.execute_script("return document.getElementById('main').dataset.loaded")


def check_landmarks(b, api, args):
    step("landmarks: rows and numbers match the API; a new ingest shows up live")
    b.open("landmarks")
    truth = {l["landmark_id"]: l for l in api.landmarks()}
    b.wait(lambda: len(landmark_rows(b)) == len(truth), f"{len(truth)} landmark rows")
    b.wait(lambda: settled(b), "the table to settle")
    rows = landmark_rows(b)
    check(len(rows) == len(truth), f"{len(rows)} rows, the API lists {len(truth)}")
    for r in rows:
        lid = r["id"]
        check(lid in truth, f"row {lid} is not in the API's list")
        check(r["aspectsText"] == str(truth[lid]["aspects"]), f"aspects of {lid}: {r['aspectsText']}")
        check(r["label"] == (truth[lid]["label"] or "(no label)"), f"label of {lid}")
        want = {a["robot_id"] for a in api.aspects(lid)}
        check(set(r["robots"]) == want, f"robots of {lid}: page {r['robots']}, API {want}")
        check(r["cells"] >= 6, "columns")
    check(text(b.one("#lm-count")).startswith(f"{len(truth)} landmark"), "the count line")

    # filters (client-side or server-side, the page says which): robot_b is nobody yet
    robot = b.one("#lm-robot")
    robot.send_keys("robot_b")
    b.wait(lambda: settled(b) and b.one("#lm-count").get_attribute("data-shown") == "0", "the robot filter to empty the table")
    b.d.execute_script("const r = document.getElementById('lm-robot'); r.value = 'robot_a'; r.dispatchEvent(new Event('input'))")
    b.wait(lambda: settled(b) and b.one("#lm-count").get_attribute("data-shown") == str(len(truth)), "the robot filter robot_a")
    b.one("#lm-reset").click()
    b.wait(lambda: settled(b) and len(landmark_rows(b)) == len(truth) and not b.one("#lm-robot").get_attribute("value"), "the reset")
    # paging over the API's cursors: pages of 5 in the page's default order (last update first)
    order = "&sort=updated_at&order=desc"
    p1 = api.ok("GET", f"/v1/landmarks?limit=5{order}")
    p2 = api.ok("GET", f"/v1/landmarks?limit=5{order}&cursor={p1['next_cursor']}")
    b.d.execute_script("const l = document.getElementById('lm-limit'); l.add(new Option('5 per page', '5')); l.value = '5'; l.dispatchEvent(new Event('change'))")
    b.wait(lambda: settled(b) and {r["id"] for r in landmark_rows(b)} == {l["landmark_id"] for l in p1["landmarks"]}, "page 1 of 5 rows")
    b.one("#lm-next").click()
    b.wait(lambda: settled(b) and {r["id"] for r in landmark_rows(b)} == {l["landmark_id"] for l in p2["landmarks"]}, "page 2 (the API's next_cursor)")
    check(text(b.one("#lm-page")) == "page 2", "the page number")
    b.one("#lm-prev").click()
    b.wait(lambda: settled(b) and {r["id"] for r in landmark_rows(b)} == {l["landmark_id"] for l in p1["landmarks"]}, "back to page 1")
    b.d.execute_script("const l = document.getElementById('lm-limit'); l.value = '50'; l.dispatchEvent(new Event('change'))")
    b.wait(lambda: settled(b) and len(landmark_rows(b)) == len(truth), "all rows again")

    # sort by aspects, descending: the first row has the most aspects
    b.one("th[data-sort=aspects] button").click()
    b.wait(lambda: b.css("th[data-sort=aspects].active") and settled(b), "the sort")
    first = landmark_rows(b)[0]
    check(first["aspects"] == max(l["aspects"] for l in truth.values()), "sorted by aspects")

    # live: a robot_b frame through gRPC, no reload
    b.d.execute_script("window.__noReload = 1")
    before = {r["id"]: r["aspects"] for r in landmark_rows(b)}
    frame = args.frames / "robot_b" / args.live_frame
    subprocess.run([str(args.binary), "ingest", str(frame), "--server", f"http://{args.grpc}"], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env={k: v for k, v in os.environ.items() if k != "LANDMARK_API_KEY"})
    after = {l["landmark_id"]: l for l in api.landmarks()}
    changed = [lid for lid, l in after.items() if before.get(lid) != l["aspects"]]
    check(len(changed) == 1, f"the ingest changed {changed}")

    def shows_it():
        rows = {r["id"]: r["aspects"] for r in landmark_rows(b)}
        return rows.get(changed[0]) == after[changed[0]]["aspects"] and len(rows) == len(after)
    b.wait(shows_it, "the new aspect to appear without a reload", timeout=20)
    check(b.d.execute_script("return window.__noReload") == 1, "the page reloaded")
    print(f"  live: {changed[0][-6:]} now has {after[changed[0]]['aspects']} aspect(s)")
    b.one("th[data-sort=updated_at] button").click()
    b.wait(lambda: b.css("th[data-sort=updated_at].active") and settled(b), "the sort by update")
    b.screenshot("landmarks")
    return after


def add_posed_aspect(api, args, lid, label):
    """A robot_b view with its pose in the map frame, fused into `lid` (yaw estimated)."""
    frames = [d for d in sorted((args.frames / "robot_b").iterdir()) if d.name.startswith(f"{label}_az") and (d / "right.png").exists()]
    check(frames, f"no robot_b frame of {label}")
    meta = json.loads((frames[0] / "meta.json").read_text())
    meta.update({"mode": "fuse", "landmark_id": lid, "label": None, "pose": {"x": 1.5, "y": 0.6, "z": 0.0, "yaw_deg": 35.0},
                 "captured_at": "2026-12-01T09:30:00Z", "observation_id": f"browser-test-{uuid.uuid4().hex[:8]}"})
    res = api.multipart("/v1/frames", frames[0], meta)
    check(res["landmark_id"] == lid and not res["created"], f"fused the posed view: {res}")
    step(f"fused {frames[0].name} with a pose into {lid[-6:]} (yaw {res['yaw_source']} {res['view_yaw_deg']:.1f}°)")


def check_landmark(b, api, lid, admin=True, name="landmark"):
    step(f"landmark page {lid[-6:]}: aspects, provenance, pictures, neighbours, admin actions={admin}")
    b.go(f"landmark/{lid}")
    lm = api.ok("GET", f"/v1/landmarks/{lid}")
    aspects = api.aspects(lid)
    b.wait(lambda: b.css("#neighbours") or b.css("section p.placeholder"), "the neighbours")
    b.images_loaded("img.spatiogram", 3)
    b.idle()
    check(text(b.one("#lm-aspects")) == str(lm["aspects"]), "aspect count")
    check(text(b.one("#lm-points")) == f"{lm['spatiogram']['points']:,}", "points")
    rows = b.css("#aspects-table tr.aspect-row")
    check(len(rows) == len(aspects), f"{len(rows)} aspect rows, API {len(aspects)}")
    for r, a in zip(rows, aspects):
        check(r.get_attribute("data-aspect") == a["aspect_id"], "aspect order")
        check(text(r.find_element(By.CSS_SELECTOR, "td.points")) == f"{a['points']:,}", "aspect points")
        check(a["robot_id"] in r.text and f"{a['view_yaw_deg']:.1f}°" in r.text and a["yaw_source"] in r.text, f"provenance of {a['aspect_id']}: {r.text}")
    # neighbours = the API's own query, itself left out
    q = api.ok("POST", "/v1/query", {"spatiogram": lm["spatiogram"], "k": 6})
    want = [m for m in q["matches"] if m["landmark_id"] != lid][:5]
    got = b.css("#neighbours tr.nb-row")
    check(len(got) == len(want), f"{len(got)} neighbours, API {len(want)}")
    for r, m in zip(got, want):
        check(r.get_attribute("data-id") == m["landmark_id"], "neighbour order")
        check(abs(float(r.get_attribute("data-similarity")) - m["similarity"]) < 1e-9, "neighbour similarity")
        check(text(r.find_element(By.CSS_SELECTOR, ".simbar-text")) == f"{m['similarity']:.3f}", "neighbour similarity text")
    check(b.css("svg.plot[aria-label='Sides seen (landmark frame)']"), "the sides-seen plot")
    if any(a["pose"] for a in aspects):
        check(b.css("svg.plot[aria-label='Map (world frame)'] circle"), "the map plot with the poses")
    has_actions = bool(b.css("#admin-actions #rebuild")) and bool(b.css("#admin-actions #delete"))
    check(has_actions == admin, f"admin actions shown: {has_actions}, expected {admin}")
    curation = len(b.css("#aspects-table button.move-aspect")) == len(rows) == len(b.css("#aspects-table button.delete-aspect"))
    check(curation == admin, f"per-aspect curation buttons shown: {curation}, expected {admin}")
    entry = text(b.one("#lm-entry"))
    want = "all" if lm["entry_aspects"] == lm["aspects"] else f"{lm['entry_aspects']} ("
    check(entry == want if want == "all" else entry.startswith(want), f"the entry count: {entry}, API {lm['entry_aspects']}")
    # per-aspect view: its own spatiogram's three pictures
    rows[0].find_element(By.CSS_SELECTOR, "button.view-aspect").click()
    b.images_loaded("#aspect-view img.spatiogram", 3)
    detail = api.ok("GET", f"/v1/landmarks/{lid}/aspects/{aspects[0]['aspect_id']}")
    check(f"{detail['spatiogram']['points']:,} points" in text(b.one("#aspect-view")), "the aspect's points")
    check(not b.errors_in_banner(), f"errors on the landmark page: {b.errors_in_banner()}")
    if name:
        b.screenshot(name)


def pick_query_frame(api, frames):
    """A robot_b stereo frame whose true label the registry finds first (by the API)."""
    prefer = ["signpost_az045", "beacon_tower_az225", "signpost_az225", "kiosk_az315"]
    dirs = sorted((frames / "robot_b").iterdir(), key=lambda p: (p.name not in prefer, prefer.index(p.name) if p.name in prefer else 0, p.name))
    for d in dirs:
        if not (d / "right.png").exists():
            continue
        label = json.loads((d / "meta.json").read_text()).get("label")
        res = api.query_frame(d)
        if res["matches"] and res["matches"][0]["label"] == label:
            return d, label, res
    raise Failure("no robot_b frame is recognised by the API itself")


def check_query(b, api, args):
    step("query by upload: top match and similarities as the API's")
    frame, label, truth = pick_query_frame(api, args.frames)
    b.go("query")
    files = b.one("#q-files")
    # the driver takes absolute paths only
    files.send_keys("\n".join(str((frame / n).resolve()) for n in ("left.png", "right.png", "meta.json")))
    b.wait(lambda: b.one("#q-meta").get_attribute("value").strip().startswith("{"), "the meta to be prefilled")
    check("left: left.png" in text(b.one("#q-files-status")), "the files were assigned")
    b.one("#q-run").click()
    b.wait(lambda: b.css("#q-matches tr.match-row"), "the matches", timeout=60)
    b.idle()
    rows = b.css("#q-matches tr.match-row")
    check(len(rows) == len(truth["matches"]), f"{len(rows)} matches, API {len(truth['matches'])}")
    top = rows[0].find_element(By.CSS_SELECTOR, "td.label a")
    check(text(top) == label, f"top match {text(top)!r}, expected {label!r}")
    for r, m in zip(rows, truth["matches"]):
        check(r.get_attribute("data-id") == m["landmark_id"], "match order")
        check(abs(float(r.get_attribute("data-similarity")) - m["similarity"]) < 1e-6, "match similarity")
        check(text(r.find_element(By.CSS_SELECTOR, "td.yaw")) == f"{m['yaw_deg']:.1f}°", "match yaw")
    check(b.css("#q-result svg.plot .dial-values"), "the yaw dial")
    check(len(b.css("#q-result svg.plot path.series")) >= 1, "the curve plot")
    check(not b.errors_in_banner(), f"errors on the query page: {b.errors_in_banner()}")
    b.screenshot("query")
    print(f"  query {frame.name}: top {label} {truth['matches'][0]['similarity']:.3f}")

    step("query with a stored landmark: itself first, at 1.000")
    some = truth["matches"][0]["landmark_id"]
    b.go(f"query?landmark={some}")
    b.wait(lambda: b.css(f"#q-matches tr.match-row[data-rank='1'][data-id='{some}']"), "the stored-landmark query", timeout=60)
    b.idle()
    top = b.one("#q-matches tr.match-row[data-rank='1']")
    check(text(top.find_element(By.CSS_SELECTOR, ".simbar-text")) == "1.000", "a landmark is its own best match")
    b.go("query")
    b.one("#q-files").send_keys("\n".join(str((frame / n).resolve()) for n in ("left.png", "right.png", "meta.json")))
    b.wait(lambda: b.one("#q-meta").get_attribute("value").strip().startswith("{"), "the meta again")

    step("an API error is shown in words")
    b.phase, old = "bad-meta", b.phase
    b.d.execute_script("const t = document.getElementById('q-meta'); t.value = '{\"camera\": {\"fx\": 1}}'; t.dispatchEvent(new Event('input'))")
    b.one("#q-run").click()
    b.wait(lambda: b.errors_in_banner(), "the error banner")
    msg = b.errors_in_banner()[0]
    check("400" in msg and "meta" in msg, f"the banner says {msg!r}")
    b.console()
    b.phase = old


def check_matrix(b, api, ids):
    step(f"similarity matrix of {len(ids)}: cells as the API's; a click opens the pair")
    b.go("matrix?ids=" + ",".join(ids))
    b.wait(lambda: len(b.css("#mx-result rect.cell")) == len(ids) ** 2, f"{len(ids) ** 2} cells", timeout=60)
    truth = api.ok("POST", "/v1/similarity-matrix", {"landmark_ids": ids})
    for c in b.css("#mx-result rect.cell"):
        i, j = int(c.get_attribute("data-row")), int(c.get_attribute("data-col"))
        check(abs(float(c.get_attribute("data-value")) - truth["values"][i][j]) < 1e-9, f"cell {i},{j}")
    b.screenshot("matrix")
    # the most alike pair of two different landmarks
    n = len(ids)
    i, j = max(((i, j) for i in range(n) for j in range(n) if i != j), key=lambda p: truth["values"][p[0]][p[1]])
    b.one(f"#mx-result rect.cell[data-row='{i}'][data-col='{j}']").click()
    b.wait(lambda: b.css("#pair-normalized"), "the pair view")
    cmp = api.ok("POST", "/v1/compare", {"a": {"landmark_id": ids[i]}, "b": {"landmark_id": ids[j]}})
    check(text(b.one("#pair-normalized")) == f"{cmp['normalized_similarity']:.3f}", "pair similarity")
    check(text(b.one("#pair-colour-weighted")) == f"{cmp['colour_weighted_similarity']:.3f}", "pair colour-weighted similarity")
    # both in the server's measure, which each names
    check(truth["measure"] == cmp["measure"], f"matrix in {truth['measure']}, compare in {cmp['measure']}")
    at_yaw = {"colour_weighted": "colour_weighted_similarity", "normalized": "normalized_similarity", "raw": "similarity"}
    check(abs(truth["values"][i][j] - cmp[at_yaw[cmp["measure"]]]) < 1e-6, "matrix and compare agree")
    b.images_loaded("#main img.spatiogram", 2)
    b.screenshot("pair")


def check_feed(b, api, lid):
    step("feed: a rebuild shows up live")
    b.go("feed")
    b.wait(lambda: "connected" in text(b.one("#feed-status")), "the feed to connect")
    api.ok("POST", f"/v1/landmarks/{lid}/rebuild")
    b.wait(lambda: b.css("#feed-rows tr.kind-rebuilt"), "the rebuilt event")
    check(b.css("#feed-rows tr.kind-created") or b.css("#feed-rows tr.kind-fused"), "the earlier ingest event")

    step("feed: a dropped stream reconnects with Last-Event-ID")
    b.d.execute_script("""
        window.__events = [];
        const f = window.fetch;
        window.fetch = function (url, opts) {
          if (String(url).startsWith('/v1/events')) window.__events.push((opts && opts.headers) || {});
          return f.apply(this, arguments);
        };
        window.landmarkDashboard.feed.stream.reconnect();""")
    last = b.d.execute_script("return window.landmarkDashboard.feed.stream.lastId")
    check(last is not None, "an event id was seen")
    b.wait(lambda: b.d.execute_script("return window.__events.length") >= 1, "the reconnect")
    sent = b.d.execute_script("return window.__events[0]['last-event-id']")
    check(sent == last, f"Last-Event-ID {sent!r}, the last id seen {last!r}")
    b.wait(lambda: "connected" in text(b.one("#feed-status")), "the feed to connect again")
    rebuilt = len(b.css("#feed-rows tr.kind-rebuilt"))
    api.ok("POST", f"/v1/landmarks/{lid}/rebuild")
    b.wait(lambda: len(b.css("#feed-rows tr.kind-rebuilt")) == rebuilt + 1, "an event after the reconnect")
    print(f"  reconnected with Last-Event-ID {sent}")
    b.screenshot("feed")

    step("feed: a new tab shows the stored events, then the live ones")
    b.d.refresh()
    b.go("feed")
    recent = api.ok("GET", "/v1/events/recent?limit=50")["events"]
    b.wait(lambda: len(b.css("#feed-rows tr.stored")) == len(recent), f"the {len(recent)} stored events")
    ids = [r.get_attribute("data-id") for r in b.css("#feed-rows tr.stored")]
    check(ids == [str(e["sequence"]) for e in reversed(recent)], f"stored events, newest first: {ids}")
    b.wait(lambda: "connected" in text(b.one("#feed-status")), "the feed to connect in the new tab")
    api.ok("POST", f"/v1/landmarks/{lid}/rebuild")
    b.wait(lambda: b.css("#feed-rows tr.kind-rebuilt:not(.stored)"), "a live event above the stored ones")


def check_curation(b, api, lid):
    step("curation buttons: move an aspect out, merge it back, delete one")
    b.go(f"landmark/{lid}")
    before = api.aspects(lid)
    moving = before[-1]["aspect_id"]
    b.one(f"tr.aspect-row[data-aspect='{moving}'] button.move-aspect").click()
    b.one(f"tr.aspect-row[data-aspect='{moving}'] button.move-aspect-confirm").click()
    b.wait(lambda: any("Moving the aspect done" in e.text for e in b.css("#banner .banner-entry.notice")), "the move notice")
    after = api.aspects(lid)
    check(len(after) == len(before) - 1 and moving not in [a["aspect_id"] for a in after], "the aspect left")
    split = [l for l in api.landmarks() if l["aspects"] == 1 and moving in [a["aspect_id"] for a in api.aspects(l["landmark_id"])]]
    check(len(split) == 1, f"a new landmark holds the moved aspect: {split}")
    new_id = split[0]["landmark_id"]
    b.go(f"landmark/{lid}")
    b.one("#merge").click()
    b.one("#merge-from").send_keys(new_id)
    b.one("#merge-confirm").click()
    b.wait(lambda: any("Merged" in e.text for e in b.css("#banner .banner-entry.notice")), "the merge notice")
    check(len(api.aspects(lid)) == len(before), "the aspect is back after the merge")
    status, _ = api.call("GET", f"/v1/landmarks/{new_id}")
    check(status == 404, f"the merged landmark answers {status}")
    b.go(f"landmark/{lid}")
    gone = api.aspects(lid)[-1]["aspect_id"]
    b.one(f"tr.aspect-row[data-aspect='{gone}'] button.delete-aspect").click()
    b.one(f"tr.aspect-row[data-aspect='{gone}'] button.delete-aspect-confirm").click()
    b.wait(lambda: any("Deleting the aspect done" in e.text for e in b.css("#banner .banner-entry.notice")), "the delete-aspect notice")
    check(len(api.aspects(lid)) == len(before) - 1, "one aspect fewer")
    check(not b.errors_in_banner(), f"errors while curating: {b.errors_in_banner()}")
    b.console()


def login(b, key):
    field = b.one("#api-key", "the login form")
    field.clear()
    field.send_keys(key)
    b.one("#login-submit").click()


def check_keys_phase(b, api, args, landmarks):
    step("auth on: the first admin key (made through the API) and a viewer key")
    status, made = api.call("POST", "/v1/admin/keys", {"name": "browser-test admin", "role": "admin"})
    check(status == 201, f"creating the admin key: {status} {made}")
    admin = made["secret"]
    api.key = admin
    viewer = api.ok("POST", "/v1/admin/keys", {"name": "browser-test viewer", "role": "viewer"})["secret"]

    step("login form on 401; a wrong key is refused in words")
    b.phase = "login"
    b.d.execute_script("sessionStorage.clear()")
    b.open("landmarks")
    b.d.refresh()
    b.one("#login-form")
    b.screenshot("login")
    login(b, "lmk_0000000000000000_" + "0" * 64)
    b.wait(lambda: b.css("#login-form") and "unknown" in text(b.one("#login-form")), "the refusal of a wrong key")
    b.console()

    step("admin key: role shown, admin actions and keys page")
    login(b, admin)
    b.wait(lambda: b.css("#role-badge") and text(b.one("#role-badge")).lower() == "admin", "the admin badge")
    b.wait(lambda: len(landmark_rows(b)) == len(api.landmarks()), "the rows with the admin key")
    check(b.one("#nav-keys").is_displayed(), "the Keys link for admin")
    b.console()
    b.phase = "admin"
    lid = max(landmarks, key=lambda l: landmarks[l]["aspects"])
    check_landmark(b, api, lid, admin=True, name=None)
    # rebuild through the page
    b.one("#rebuild").click()
    b.wait(lambda: any("Rebuilt" in e.text for e in b.css("#banner .banner-entry.notice")), "the rebuild notice")
    check_curation(b, api, lid)

    b.go("keys")
    b.wait(lambda: len(b.css("#keys-rows tr.key-row")) == 2, "the two keys")
    b.one("#key-name").send_keys("ci robot")
    b.d.execute_script("const r = document.getElementById('key-role'); r.value = 'robot'; r.dispatchEvent(new Event('change'))")
    b.one("#key-robot").send_keys("robot_b")
    b.one("#key-create").click()
    secret = text(b.one("#key-secret"))
    check(secret.startswith("lmk_"), f"the secret {secret!r}")
    check(b.one("#key-copy").is_displayed(), "the copy button")
    keys = api.ok("GET", "/v1/admin/keys")["keys"]
    made = [k for k in keys if k["name"] == "ci robot"]
    check(len(made) == 1 and made[0]["role"] == "robot" and made[0]["robot_id"] == "robot_b", f"the new key: {made}")
    b.wait(lambda: len(b.css("#keys-rows tr.key-row")) == 3, "three keys")
    status, _ = api.call("GET", "/v1/landmarks?limit=1", key=secret)
    check(status == 200, "the new key works")
    b.screenshot("keys")
    b.one(f"tr.key-row[data-key='{made[0]['key_id']}'] button.revoke").click()
    b.one(f"tr.key-row[data-key='{made[0]['key_id']}'] button.revoke-confirm").click()
    b.wait(lambda: "revoked" in text(b.one(f"tr.key-row[data-key='{made[0]['key_id']}'] td.key-state")), "the revocation")
    status, _ = api.call("GET", "/v1/landmarks?limit=1", key=secret)
    check(status == 401, f"the revoked key still works ({status})")

    # delete a one-aspect landmark through the page
    victim = min(landmarks, key=lambda l: (landmarks[l]["aspects"], l))
    b.go(f"landmark/{victim}")
    b.one("#delete").click()
    b.one("#delete-confirm").click()
    b.wait(lambda: any("Deleted" in e.text for e in b.css("#banner .banner-entry.notice")), "the delete notice")
    status, _ = api.call("GET", f"/v1/landmarks/{victim}")
    check(status == 404, f"the deleted landmark answers {status}")
    b.wait(lambda: len(landmark_rows(b)) == len(api.landmarks()), "the list without it")
    b.console()

    step("viewer key: no admin actions, no keys page")
    b.phase = "login"
    b.one("#logout").click()
    b.one("#login-form")
    b.console()
    login(b, viewer)
    b.phase = "viewer"
    b.wait(lambda: b.css("#role-badge") and text(b.one("#role-badge")).lower() == "viewer", "the viewer badge")
    check("read" in text(b.one("#role-allows")), "what the role allows")
    b.wait(lambda: len(landmark_rows(b)) == len(api.landmarks()), "the rows with the viewer key")
    check(not b.one("#nav-keys").is_displayed(), "no Keys link for a viewer")
    check_landmark(b, api, lid, admin=False, name="landmark-viewer")
    b.go("keys")
    refused = b.one("#keys-refused")
    check("admin" in text(refused), "the keys page refuses a viewer")
    check(not b.css("#key-form"), "no key form for a viewer")
    b.console()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--base", required=True)
    ap.add_argument("--api", required=True)
    ap.add_argument("--grpc", required=True)
    ap.add_argument("--binary", required=True, type=pathlib.Path)
    ap.add_argument("--frames", required=True, type=pathlib.Path)
    ap.add_argument("--out", default=str(ROOT / "target" / "browser"), type=pathlib.Path)
    ap.add_argument("--live-frame", default="bench_az135", help="the robot_b frame ingested while the table is open")
    args = ap.parse_args()
    t0 = time.time()
    api = Api(args.api)
    check(api.ok("GET", "/v1/admin/keys")["keys"] == [], "the server must start without keys")
    b = Browser(args.base, args.out, os.environ.get("UPDATE_SCREENSHOTS") == "1")
    try:
        b.phase = "anon"
        landmarks = check_landmarks(b, api, args)
        ids = list(landmarks)
        lid = max(ids, key=lambda l: landmarks[l]["aspects"])
        add_posed_aspect(api, args, lid, landmarks[lid]["label"])
        check_landmark(b, api, lid, admin=True)
        check_query(b, api, args)
        check_matrix(b, api, ids[:8])
        check_feed(b, api, lid)
        check_keys_phase(b, api, args, landmarks)
        b.console()
    except Failure as e:
        b.console()
        try:
            b.screenshot("failure")
        except Exception:  # noqa: BLE001 - the failure matters, not the picture
            pass
        print(f"FAIL: {e}")
        for p in b.problems:
            print(f"  {p}")
        sys.exit(1)
    finally:
        b.quit()
    if b.problems:
        print("FAIL: browser console errors:")
        for p in b.problems:
            print(f"  {p}")
        sys.exit(1)
    print(f"PASS: dashboard browser test ({time.time() - t0:.0f} s)")


if __name__ == "__main__":
    main()
