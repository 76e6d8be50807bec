"""The HTML report and the PNG (gripselect.report.html).

The browser tests drive Debian's headless ``chromium`` over the DevTools protocol on a
pipe (``--remote-debugging-pipe``: no websocket, no extra Python package).  They load
the report from a file with every host name unresolvable, and check that the page
raises no console error or exception, makes no network request, draws both views, and
that screenshots of the views hold pixels of each role colour (grip, clamp, exposed).
Without chromium (``make test`` installs it where it can) they are skipped, with the
reason.  A negative control checks that the harness does see errors and requests.
"""

from __future__ import annotations

import base64
import colorsys
import io
import json
import os
import re
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from flatgen import box, prism
from gripselect import plan
from gripselect.cli import app
from gripselect.report import validate
from gripselect.report.html import PALETTE, face_roles, html_report, view_model, write_html, write_png

CUBE = str(resources.files("gripselect") / "examples" / "cube.flat")
MAX_HTML_BYTES = 8_000_000  # the plotly.js bundle is ~4.8 MB; the data must stay small


# -- the plans ----------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def cube_plan():
    # the thesis' cube trial: clamp #1 (f1 & f4), grip #2 (f2 & f5), S2 (= f2) exposed
    return plan(CUBE, gripper="cdws-gripper", vise="cdws-vise", rest_on="f4", expose=["S2"])


@pytest.fixture(scope="module")
def bracket_plan(tmp_path_factory):
    # an L-shaped bracket with a through hole (a cylinder face), lying on f1, f3 exposed:
    # grip #4 (f4 & f6, across the upright), clamp #5 (f8 & f9, the end faces)
    profile = [(0, 0), (120, 0), (120, 30), (40, 30), (40, 90), (0, 90)]
    path = tmp_path_factory.mktemp("bracket") / "bracket.flat"
    path.write_text(prism(profile, 60, holes=[(80, 15, 8)], name="bracket"))
    # (the thesis' hand-over rule: by geometry the grip may also hold the end faces above
    # the jaws, and does, since it scores higher; these tests want two distinct pairs)
    return plan(path, gripper="schunk-egl90", vise="orange-vise-ov45-160ss3", rest_on="f1", units="mm", expose=["f3"],
                handover="faces")


@pytest.fixture(scope="module")
def reports(tmp_path_factory, cube_plan, bracket_plan):
    out = tmp_path_factory.mktemp("reports")
    paths = {}
    for name, p in (("cube", cube_plan), ("bracket", bracket_plan)):
        paths[name] = write_html(p, out / f"{name}.html")
    return paths


def test_the_two_plans_are_what_the_tests_expect(cube_plan, bracket_plan):
    sel = cube_plan.selection
    assert (sel.status, sel.clamp, sel.grip) == ("ok", 1, 2)
    sel = bracket_plan.selection
    assert sel.status == "ok"
    assert bracket_plan.candidate(sel.grip).faces == ("f4", "f6")
    assert bracket_plan.candidate(sel.clamp).faces == ("f8", "f9")
    assert any(f.kind == "cylinder" for f in bracket_plan.part.faces)


# -- without a browser ----------------------------------------------------------------------------------


def test_roles_follow_each_views_priority(cube_plan):
    # f2 is both a grip face and exposed: the grasp view shows the grip, the clamp view
    # what the vise must leave free
    names = [f.name for f in cube_plan.part.faces]
    grasp = dict(zip(names, face_roles(cube_plan, "grasp")))
    clamp = dict(zip(names, face_roles(cube_plan, "clamp")))
    assert grasp == {"f1": "clamp", "f2": "grip", "f3": "other", "f4": "clamp", "f5": "grip", "f6": "other"}
    assert clamp == {"f1": "clamp", "f2": "exposed", "f3": "other", "f4": "clamp", "f5": "grip", "f6": "other"}


@pytest.mark.extra("report")
def test_html_is_self_contained(reports):
    for path in reports.values():
        text = path.read_text(encoding="utf-8")
        size = path.stat().st_size
        assert 1_000_000 < size < MAX_HTML_BYTES, size
        assert text.startswith("<!DOCTYPE html>")
        # the markup (script bodies left out: the plotly.js source mentions URLs it never
        # loads here; the browser test below checks what the page does) loads nothing
        markup = re.sub(r"(<script[^>]*>).*?(</script>)", r"\1\2", text, flags=re.S | re.I)
        assert not re.search(r"<script[^>]*\bsrc\s*=", markup, re.I)
        assert not re.search(r"<link\b", markup, re.I)
        assert not re.search(r"""\b(src|href|action|data)\s*=\s*["']?\s*([a-z]+:)?//""", markup, re.I)
        assert not re.search(r"@import|url\(", markup, re.I)
        assert markup.count("<script") == 4  # view data, plan data, plotly.js, the page's script
        # and the browser is told to forbid any request
        csp = re.search(r'http-equiv="Content-Security-Policy" content="([^"]+)"', text).group(1)
        assert "default-src 'none'" in csp and "connect-src 'none'" in csp
        assert "plotly.js v" in text  # the bundle is inlined


@pytest.mark.extra("report")
def test_html_embeds_the_plan_json(reports, cube_plan):
    text = reports["cube"].read_text(encoding="utf-8")
    doc = json.loads(re.search(r'<script type="application/json" id="gs-plan-data">(.*?)</script>', text, re.S).group(1))
    validate(doc)
    assert doc["selection"]["grip"]["candidate"] == 2
    view = json.loads(re.search(r'<script type="application/json" id="gs-view-data">(.*?)</script>', text, re.S).group(1))
    assert view["grasp_frame"] == "world" and view["table"] is not None
    assert [c["id"] for c in view["candidates"]] == [1, 2, 3]
    assert view["exposed"] == {"f2": ["S2"]}
    # every candidate with its score and failure codes in the table
    for code in ("bad_orientation", "exposed_face"):
        assert re.search(rf'<span class="code" title="[^"]+">{code}</span>', text)
    assert text.count('<tr class="cand') == 3
    assert "PARSER" in text and "SELECTOR" in text


def test_view_model_poses_match_the_plan(cube_plan):
    view = view_model(cube_plan)
    c2 = view["candidates"][1]
    ev = cube_plan.grips[1]
    assert len(c2["grip"]["poses"]) == len(ev.poses) > 0
    for pose, gp in zip(c2["grip"]["poses"], ev.poses):
        # the grasp view is the world frame: gripper2scene is gripper2world
        np.testing.assert_allclose(pose["gripper2scene"], gp.gripper2world, atol=1e-5)  # rounded to 1e-6
    assert "vise_boxes" in view["candidates"][0] and "gripper_boxes" in c2


@pytest.mark.extra("report")
def test_verification_is_shown(cube_plan):
    class V:  # what gripselect.sim returns: objects with to_dict()
        def __init__(self, cid, held):
            self.d = {"candidate": cid, "held": held, "slip_mm": 0.25, "rotation_deg": 1.5, "reason": "held" if held else "slipped"}

        def to_dict(self):
            return dict(self.d)

    text = html_report(cube_plan, verification=[V(2, True), V(3, False)])
    part = text.split('<section id="verification">', 1)[1].split("</section>", 1)[0]
    for key in ("candidate", "held", "slip_mm", "rotation_deg", "reason", "slipped"):
        assert key in part


def _role_pixels(rgb: np.ndarray) -> dict[str, int]:
    """How many pixels have the hue of each role colour (saturated; any brightness)."""
    px = rgb.reshape(-1, 3).astype(float) / 255
    mx, mn = px.max(axis=1), px.min(axis=1)
    sat = np.where(mx > 0, (mx - mn) / np.maximum(mx, 1e-9), 0)
    r, g, b = px.T
    d = np.maximum(mx - mn, 1e-9)
    h = np.where(mx == r, ((g - b) / d) % 6, np.where(mx == g, (b - r) / d + 2, (r - g) / d + 4)) * 60
    out = {}
    for role in ("grip", "clamp", "exposed"):
        hh, ss, vv = colorsys.rgb_to_hsv(*[int(PALETTE[role][i:i + 2], 16) / 255 for i in (1, 3, 5)])
        dh = np.abs((h - hh * 360 + 180) % 360 - 180)
        out[role] = int(np.sum((dh < 8) & (sat > 0.6) & (mx > 0.25)))
    return out


@pytest.mark.extra("report")
def test_png(tmp_path, cube_plan, bracket_plan):
    from PIL import Image

    for name, p in (("cube", cube_plan), ("bracket", bracket_plan)):
        path = write_png(p, tmp_path / f"{name}.png", size=(1200, 560))
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        im = np.asarray(Image.open(path).convert("RGB"))
        assert im.shape == (560, 1200, 3)
        views = im[: int(0.9 * im.shape[0])]  # above the legend (whose swatches have the colours)
        left, right = _role_pixels(views[:, :600]), _role_pixels(views[:, 600:])
        # grasp view: grip and clamp faces; clamp view: clamp and exposed faces
        assert left["grip"] > 1000 and left["clamp"] > 300, (name, left)
        assert right["clamp"] > 300 and right["exposed"] > 300, (name, right)


@pytest.mark.extra("report")
def test_png_clamp_view_of_a_small_part_in_a_big_vise(tmp_path):
    # a 12 × 10 × 8 mm block in a 200 mm vise whose jaws stand 31 mm high: drawn whole,
    # the vise made the part a speck, hidden behind the near jaw (0 pixels of its exposed
    # top); the view now shows the vise around the part (CLAMP_VIEW_MARGIN_MM), from
    # higher up, through translucent jaws
    from PIL import Image

    path = tmp_path / "small.flat"
    path.write_text(box(12, 10, 8, name="small"))
    p = plan(path, gripper="robotiq-2f85", vise="orange-vise-ov6-200ds3", rest_on="-z", units="mm", expose=["f3"])
    assert p.selection.clamp is not None and p.part.face("f3").normal[2] > 0.99
    im = np.asarray(Image.open(write_png(p, tmp_path / "small.png", size=(1200, 560))).convert("RGB"))
    right = _role_pixels(im[: int(0.9 * im.shape[0]), 600:])
    assert right["exposed"] > 150, right


@pytest.mark.extra("report")
def test_cli_plan_html_png_and_demo(tmp_path, monkeypatch):
    runner = CliRunner()
    html, png = tmp_path / "r" / "cube.html", tmp_path / "r" / "cube.png"
    r = runner.invoke(app, ["plan", CUBE, "-g", "cdws-gripper", "-V", "cdws-vise", "--rest-on", "f4", "--expose", "S2",
                            "--html", str(html), "--png", str(png)])
    assert r.exit_code == 0, r.output
    assert html.stat().st_size > 1_000_000 and png.read_bytes()[:4] == b"\x89PNG"
    assert f"wrote {html}" in r.stdout
    r = runner.invoke(app, ["demo", "--output", str(tmp_path / "out")])
    assert r.exit_code == 0, r.output
    for name in ("cube-plan.json", "cube-report.html", "cube.png"):
        assert (tmp_path / "out" / name).stat().st_size > 0, name


@pytest.mark.extra("report")
def test_unwritable_path_is_an_error(tmp_path, cube_plan):
    from gripselect.errors import GripselectError

    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(GripselectError, match="cannot write"):
        write_html(cube_plan, blocker / "report.html")


# -- in headless Chromium ---------------------------------------------------------------------------


def _chromium() -> str | None:
    for name in (os.environ.get("GRIPSELECT_CHROMIUM"), "chromium", "chromium-browser", "google-chrome"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def _high_fd(fd: int) -> int:
    import fcntl

    high = fcntl.fcntl(fd, fcntl.F_DUPFD, 10)
    os.close(fd)
    return high


class Chromium:
    """Headless Chromium driven over the DevTools protocol on a pipe (fd 3 in, fd 4 out)."""

    def __init__(self, exe: str, size=(1400, 1000)):
        self.profile = tempfile.mkdtemp(prefix="gripselect-chromium-")
        to_chrome_r, self._w = os.pipe()
        self._r, from_chrome_w = os.pipe()
        # the child's ends move above fd 9, so that the redirections below cannot clash
        to_chrome_r, from_chrome_w = (_high_fd(fd) for fd in (to_chrome_r, from_chrome_w))
        args = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                "--remote-debugging-pipe", f"--user-data-dir={self.profile}", "--no-first-run", "--no-default-browser-check",
                "--disable-background-networking", "--disable-component-update", "--disable-sync", "--disable-quic",
                "--disable-extensions", "--disable-default-apps", "--host-resolver-rules=MAP * ~NOTFOUND",
                f"--window-size={size[0]},{size[1]}", "--hide-scrollbars", "about:blank"]
        # a tiny Python trampoline moves the pipe ends to the fds chromium reads (3) and
        # writes (4), then becomes chromium (dash cannot redirect fds above 9)
        trampoline = "import os, sys; os.dup2(int(sys.argv[1]), 3); os.dup2(int(sys.argv[2]), 4); os.execv(sys.argv[3], sys.argv[3:])"
        self.proc = subprocess.Popen([sys.executable, "-c", trampoline, str(to_chrome_r), str(from_chrome_w), *args],
                                     pass_fds=(to_chrome_r, from_chrome_w), stdin=subprocess.DEVNULL,
                                     stdout=subprocess.DEVNULL, stderr=open(os.path.join(self.profile, "stderr.log"), "wb"),
                                     start_new_session=True)
        os.close(to_chrome_r)
        os.close(from_chrome_w)
        self._buf = b""
        self._id = 0
        self.events: list[dict] = []
        self.size = size

    def send(self, method: str, params: dict | None = None, session: str | None = None, timeout: float = 30.0) -> dict:
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self._w, json.dumps(msg).encode() + b"\0")
        end = time.monotonic() + timeout
        while True:
            m = self._next(end)
            if m.get("id") == self._id:
                if "error" in m:
                    raise RuntimeError(f"{method}: {m['error']}")
                return m.get("result", {})
            self.events.append(m)

    def _next(self, end: float) -> dict:
        while b"\0" not in self._buf:
            left = end - time.monotonic()
            if left <= 0:
                raise TimeoutError("chromium did not answer")
            ready, _, _ = select.select([self._r], [], [], left)
            if ready:
                chunk = os.read(self._r, 1 << 20)
                if not chunk:
                    raise EOFError("chromium closed the pipe")
                self._buf += chunk
        raw, self._buf = self._buf.split(b"\0", 1)
        return json.loads(raw)

    def open(self, url: str) -> "Page":
        target = self.send("Target.createTarget", {"url": "about:blank"})["targetId"]
        session = self.send("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        page = Page(self, session)
        for domain in ("Page", "Runtime", "Log", "Network"):
            self.send(f"{domain}.enable", session=session)
        self.send("Emulation.setDeviceMetricsOverride", {"width": self.size[0], "height": self.size[1], "deviceScaleFactor": 1,
                                                        "mobile": False}, session=session)
        page.start = len(self.events)
        self.send("Page.navigate", {"url": url}, session=session)
        return page

    def close(self) -> None:
        try:
            self.send("Browser.close", timeout=5)
            self.proc.wait(timeout=10)
        except Exception:
            pass
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)  # our own session only
            except ProcessLookupError:
                pass
            self.proc.wait(timeout=10)
        for fd in (self._r, self._w):
            try:
                os.close(fd)
            except OSError:
                pass
        shutil.rmtree(self.profile, ignore_errors=True)


class Page:
    def __init__(self, browser: Chromium, session: str):
        self.b = browser
        self.session = session
        self.start = 0

    def eval(self, expression: str, timeout: float = 30.0):
        r = self.b.send("Runtime.evaluate", {"expression": expression, "returnByValue": True, "awaitPromise": True},
                        session=self.session, timeout=timeout)
        if "exceptionDetails" in r:
            raise RuntimeError(f"{expression}: {r['exceptionDetails']}")
        return r["result"].get("value")

    def wait_for(self, expression: str, timeout: float = 30.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self.eval(expression):
                return
            time.sleep(0.1)
        raise TimeoutError(f"page never reached {expression}")

    def mine(self) -> list[dict]:
        return [e for e in self.b.events[self.start:] if e.get("sessionId") == self.session]

    def errors(self) -> list[str]:
        out = []
        for e in self.mine():
            m, p = e.get("method"), e.get("params", {})
            if m == "Runtime.exceptionThrown":
                out.append("exception: " + json.dumps(p.get("exceptionDetails", {}))[:500])
            elif m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                out.append("console.error: " + json.dumps(p.get("args", []))[:500])
            elif m == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
                out.append("log: " + p["entry"].get("text", "")[:500])
        return out

    def requests(self, own_url: str) -> list[str]:
        """Every request but the page's own document (file://) and inline data."""
        out = []
        for e in self.mine():
            m, p = e.get("method"), e.get("params", {})
            if m == "Network.requestWillBeSent":
                url = p["request"]["url"]
                if url != own_url and not url.startswith(("data:", "blob:")):
                    out.append(url)
            elif m == "Network.webSocketCreated":
                out.append(p.get("url", "websocket"))
        return out

    def screenshot(self, selector: str) -> np.ndarray:
        from PIL import Image

        rect = self.eval(f"JSON.stringify(document.querySelector({json.dumps(selector)}).getBoundingClientRect())")
        r = json.loads(rect)
        clip = {"x": r["x"], "y": r["y"], "width": r["width"], "height": r["height"], "scale": 1}
        data = self.b.send("Page.captureScreenshot", {"format": "png", "clip": clip}, session=self.session)["data"]
        return np.asarray(Image.open(io.BytesIO(base64.b64decode(data))).convert("RGB"))


@pytest.fixture(scope="module")
def browser():
    exe = _chromium()
    if exe is None:
        pytest.skip("headless Chromium is not installed (Debian: apt-get install chromium; `make test` does it as root)")
    b = Chromium(exe)
    try:
        b.send("Browser.getVersion", timeout=30)
    except Exception as exc:  # pragma: no cover - a broken install
        log = Path(b.profile, "stderr.log")
        tail = log.read_text(errors="replace")[-800:] if log.exists() else ""
        b.close()
        pytest.skip(f"{exe} does not start headless: {exc}; its stderr ends: {tail}")
    yield b
    b.close()


def _load(browser, path: Path) -> tuple[Page, str]:
    url = path.resolve().as_uri()
    page = browser.open(url)
    page.wait_for("document.readyState === 'complete' && window.gripselectReady === true", timeout=45)
    return page, url


def _hide_legends(page: Page) -> None:
    # the plot legends carry role-coloured swatches: hide them so pixels come from the scene
    page.eval("Promise.all(Array.from(document.querySelectorAll('.js-plotly-plot'))"
              ".map(d => Plotly.relayout(d, {showlegend: false}))).then(() => true)")


def _webgl(page: Page) -> bool:
    return bool(page.eval("!!document.createElement('canvas').getContext('webgl')"))


def test_harness_sees_errors_and_requests(browser, tmp_path):
    # negative control: a page that logs an error, throws, and fetches an image
    bad = tmp_path / "bad.html"
    bad.write_text('<!DOCTYPE html><html><body><img src="http://example.invalid/x.png">'
                   '<script>console.error("boom"); setTimeout(() => { throw new Error("bang") }, 0);'
                   'window.gripselectReady = true;</script></body></html>')
    page, url = _load(browser, bad)
    time.sleep(0.5)
    page.eval("1")  # drain events
    errors = " ".join(page.errors())
    assert "boom" in errors and "bang" in errors
    assert any("example.invalid" in u for u in page.requests(url))


@pytest.mark.extra("report")
@pytest.mark.parametrize("name", ["cube", "bracket"])
def test_page_loads_clean_offline_and_draws_the_roles(browser, reports, name):
    page, url = _load(browser, reports[name])
    assert page.eval("document.querySelectorAll('#gs-grasp .main-svg, #gs-clamp .main-svg').length") > 0
    assert page.eval("performance.getEntriesByType('resource').length") == 0
    if not _webgl(page):
        pytest.skip("this chromium has no WebGL (SwiftShader): cannot draw the 3-D views")
    _hide_legends(page)
    grasp = _role_pixels(page.screenshot("#gs-grasp"))
    clamp = _role_pixels(page.screenshot("#gs-clamp"))
    # the grasp view shows the grip and clamp faces, the clamp view the clamp and exposed faces
    # (the devices' colours are unsaturated and the legends hidden: the floor is 0 pixels)
    assert grasp["grip"] > 1000 and grasp["clamp"] > 400, grasp
    assert clamp["clamp"] > 400 and clamp["exposed"] > 400, clamp
    assert page.errors() == []
    assert page.requests(url) == []


PADS = ("(() => { const t = document.getElementById('gs-grasp').data.find(t => t.name === 'gripper pads');"
        " return JSON.stringify([t.x, t.y, t.z]) })()")


@pytest.mark.extra("report")
def test_selecting_a_candidate_shows_its_poses(browser, reports):
    page, url = _load(browser, reports["cube"])
    assert "the selection" in page.eval("document.getElementById('gs-showing').textContent")
    # candidate 3 (f3 & f6), practical as a grip: shown as the grip, with the selected clamp #1
    page.eval("document.querySelector('tr.cand[data-cid=\"3\"]').click(); true")
    page.wait_for("window.gripselect.state.grip === 3 && window.gripselect.state.clamp === 1")
    page.wait_for("document.getElementById('gs-grip-pose').options.length > 0")
    assert page.eval("document.getElementById('gs-showing').textContent") == "grip #3 with the selected clamp #1"
    details = page.eval("document.getElementById('gs-details').textContent")
    assert "#3 f3 & f6" in details and "As a grip" in details and "As a clamp" in details and "pose 1 of" in details
    assert "At the hand-over: grip #3 with clamp #1" in details
    n = page.eval("document.getElementById('gs-grip-pose').options.length")
    assert n == len(json.loads(page.eval("JSON.stringify(window.gripselect.view.candidates[2].grip.poses)")))
    # the legend names the candidate shown
    names = page.eval("JSON.stringify(document.getElementById('gs-grasp').data.map(t => t.name))")
    assert "grip faces (#3: f3 & f6)" in json.loads(names)
    # choose another pose: the gripper moves
    before = page.eval(PADS)
    page.eval("(() => { const s = document.getElementById('gs-grip-pose'); s.value = String(s.options.length - 1);"
              " s.dispatchEvent(new Event('change')); return true })()")
    page.wait_for("window.gripselect.state.gripPose > 0")
    time.sleep(0.3)
    after = page.eval(PADS)
    assert before != after
    assert f"pose {n} of {n}" in page.eval("document.getElementById('gs-details').textContent")
    # candidate 1 fails as a grip: its failure is listed with its message
    page.eval("document.querySelector('tr.cand[data-cid=\"1\"]').click(); true")
    page.wait_for("window.gripselect.state.grip === 1")
    details = page.eval("document.getElementById('gs-details').textContent")
    assert "bad_orientation" in details and "not practical" in details
    # back to the selection
    page.eval("document.getElementById('gs-reset').click(); true")
    page.wait_for("window.gripselect.state.grip === 2 && window.gripselect.state.clamp === 1")
    names = json.loads(page.eval("JSON.stringify(document.getElementById('gs-clamp').data.map(t => t.name))"))
    assert any(n.endswith("at hand-over") for n in names)
    assert page.errors() == []
    assert page.requests(url) == []


# -- "why not this one?" ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def slab_report(tmp_path_factory):
    # a 2 × 3 × 4 in slab on its 2 × 3 face, a 2F-85 alone, posed best first: #3 is never posed
    out = tmp_path_factory.mktemp("slab")
    path = out / "slab.flat"
    path.write_text(box(2, 3, 4, name="slab"))
    p = plan(path, gripper="robotiq-2f85", rest_on="-z", posing="best")
    assert [e.candidate for e in p.grips if e.pending] == [3]
    return p, write_html(p, out / "slab.html")


def test_patches_are_drawn_at_true_size_with_their_areas(cube_plan, bracket_plan):
    for p in (cube_plan, bracket_plan):
        view = view_model(p)
        cand = next(c for c in view["candidates"] if c["id"] == p.selection.grip)
        poses = p.grips[p.selection.grip - 1].poses
        for vp, gp in zip(cand["grip"]["poses"], poses):
            for k, patch in enumerate(vp["patches"]):
                assert patch["face"] == p.candidate(p.selection.grip).faces[k]
                assert patch["area_mm2"] == pytest.approx(gp.patches[k].area, abs=1e-3)
                tris = np.asarray(patch["tris"], dtype=float).reshape(-1, 3, 3)
                drawn = 0.5 * np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]), axis=1).sum()
                assert drawn == pytest.approx(gp.patches[k].area, rel=1e-3)  # a tiny contact is drawn tiny
            # the labels sit beside the pads, outside every gripper box
            from gripselect.collision import gripper_boxes

            g2p = np.asarray(gp.gripper2part, dtype=float)
            for label in vp["labels"]:
                q = (np.linalg.inv(g2p) @ np.array([*label, 1.0]))[:3]
                for b in gripper_boxes(p.setup.gripper, p.candidate(p.selection.grip).width):
                    assert np.any(np.abs(q - b.center) > b.size / 2), (b.name, q)


@pytest.mark.extra("report")
def test_view_model_marks_not_evaluated_and_best_refused(slab_report, cube_plan):
    p, _ = slab_report
    view = view_model(p)
    st = {c["id"]: c["grip"]["status"] for c in view["candidates"]}
    assert st[3] == "not_evaluated" and "failed" in st.values() and "practical" in st.values()
    refused = plan(CUBE, gripper="robotiq-2f85", vise="cdws-vise", rest_on="f4")  # 127 mm: too wide for 85 mm
    v = view_model(refused)
    r = v["selection"]["refused"]["grip"]
    assert refused.selection.grip is None and r["code"] in {"too_wide", "bad_orientation", "overload"}
    assert set(r["faces"]) == set(refused.candidate(r["candidate"]).faces)
    assert v["selection"]["refused"]["clamp"] is None  # a clamp was selected
    assert view_model(cube_plan)["selection"]["refused"] == {"grip": None, "clamp": None}


@pytest.mark.extra("report")
def test_png_of_a_refused_part_shows_the_best_refused_candidate(tmp_path):
    from PIL import Image

    refused = plan(CUBE, gripper="robotiq-2f85", vise="cdws-vise", rest_on="f4")
    img = np.asarray(Image.open(write_png(refused, tmp_path / "r.png", size=(1200, 560))).convert("RGB")).astype(int)
    purple = np.array([int(PALETTE["refused"][i:i + 2], 16) for i in (1, 3, 5)])
    # the refused faces are drawn (shaded) in their colour: many pixels near its hue
    near = np.abs(img - purple).sum(axis=2) < 90
    assert near.sum() > 2000, near.sum()


@pytest.mark.extra("report")
def test_html_table_is_best_first_and_labels_unposed(slab_report):
    p, path = slab_report
    text = path.read_text(encoding="utf-8")
    rows = re.findall(r'<tr class="cand[^"]*" data-cid="(\d+)" data-rank="(\d+)"', text)
    ranks = {int(c): int(r) for c, r in rows}
    practical = [e.candidate for e in p.grips if e.practical]
    assert all(ranks[c] < ranks[3] for c in practical)  # practical first, then not evaluated, then failed
    assert all(ranks[3] < ranks[e.candidate] for e in p.grips if e.failures)
    assert 'data-grip="not_evaluated"' in text and "not evaluated (best-first stopped)" in text


def _visible_ids(page) -> list[int]:
    return json.loads(page.eval("JSON.stringify(Array.from(document.querySelectorAll('#gs-cands tr.cand'))"
                                ".filter(r => !r.hidden).map(r => Number(r.dataset.cid)))"))


@pytest.mark.extra("report")
def test_picking_a_grip_shows_it_against_the_selected_clamp(browser, reports, cube_plan):
    from gripselect.collision import boxes_collide, gripper_boxes, vise_boxes

    page, url = _load(browser, reports["cube"])
    sel = cube_plan.selection
    cp = cube_plan.clamps[sel.clamp - 1].poses[sel.clamp_pose]
    for cid in (2, 3):
        page.eval(f"document.querySelector('tr.cand[data-cid=\"{cid}\"] button.pick[data-role=\"grip\"]').click(); true")
        page.wait_for(f"window.gripselect.state.grip === {cid} && window.gripselect.state.clamp === {sel.clamp}")
        gp = cube_plan.grips[cid - 1].poses[0]
        expected = boxes_collide(gripper_boxes(cube_plan.setup.gripper, cube_plan.candidate(cid).width), gp.gripper2part,
                                 vise_boxes(cube_plan.setup.vise, cube_plan.candidate(sel.clamp).width), cp.vise2part)
        got = json.loads(page.eval("JSON.stringify(window.gripselect.collisions())"))
        assert sorted(map(tuple, got)) == sorted(expected), cid
        time.sleep(0.3)
        names = json.loads(page.eval("JSON.stringify(document.getElementById('gs-clamp').data.map(t => t.name))"))
        handover = page.eval("document.getElementById('gs-handover').textContent")
        if expected:  # grip #3 at its first pose: pad1 and finger1 hit the vise bed
            assert any(n.startswith("colliding: ") and "pad1" in n for n in names), names
            assert any(n.startswith("colliding: ") and "bed" in n for n in names), names
            assert "collides with the vise" in handover and "pad1 hits bed" in handover
        else:
            assert not any(n.startswith("colliding") for n in names)
            assert "no collision" in handover
        assert any(n.endswith("at hand-over") for n in names)
    # picking a clamp shows it with the selected grip
    page.eval("document.querySelector('tr.cand[data-cid=\"3\"] button.pick[data-role=\"clamp\"]').click(); true")
    page.wait_for(f"window.gripselect.state.clamp === 3 && window.gripselect.state.grip === {sel.grip}")
    assert page.eval("document.getElementById('gs-showing').textContent") == f"clamp #3 with the selected grip #{sel.grip}"
    assert page.eval("document.querySelector('tr.cand[data-cid=\"3\"]').classList.contains('shown-clamp')")
    assert page.errors() == [] and page.requests(url) == []


@pytest.mark.extra("report")
def test_contacts_drawn_and_clamp_view_framed(browser, reports, bracket_plan):
    page, url = _load(browser, reports["bracket"])
    traces = json.loads(page.eval("JSON.stringify(document.getElementById('gs-grasp').data.map(t => [t.name, t.text || null]))"))
    areas = [t for n, t in traces if n == "contact areas"][0]
    pose = bracket_plan.grips[bracket_plan.selection.grip - 1].poses[bracket_plan.selection.grip_pose]
    faces = bracket_plan.candidate(bracket_plan.selection.grip).faces
    for k, text in enumerate(areas):
        assert text.startswith(faces[k] + " · ") and text.endswith(" mm²")
        assert float(text.split(" · ")[1].split()[0]) == pytest.approx(pose.patches[k].area, rel=1e-3)
    assert any(n == "contact patches" for n, _ in traces)
    # the clamp view's axes frame the part in the vise, not the whole vise
    rng = json.loads(page.eval("JSON.stringify(['xaxis','yaxis','zaxis'].map(a => "
                               "document.getElementById('gs-clamp').layout.scene[a].range))"))
    cp = bracket_plan.clamps[bracket_plan.selection.clamp - 1].poses[bracket_plan.selection.clamp_pose]
    v = (np.asarray(bracket_plan.part.vertices) @ np.asarray(cp.part2vise)[:3, :3].T) + np.asarray(cp.part2vise)[:3, 3]
    lo, hi = v.min(axis=0), v.max(axis=0)
    margin = max(0.5 * float((hi - lo).max()), 10.0)
    np.testing.assert_allclose(np.array(rng)[:, 0], lo - margin, atol=1e-3)
    np.testing.assert_allclose(np.array(rng)[:, 1], hi + margin, atol=1e-3)
    assert page.errors() == [] and page.requests(url) == []


@pytest.mark.extra("report")
def test_sorting_and_filtering_the_table(browser, slab_report):
    p, path = slab_report
    page, url = _load(browser, path)
    by_rank = _visible_ids(page)
    widths = {c.id: c.width for c in p.candidates}
    page.eval("document.querySelector('#gs-cands th[data-sort=\"width\"]').click(); true")
    ids = _visible_ids(page)
    assert [widths[i] for i in ids] == sorted(widths[i] for i in ids)
    page.eval("document.querySelector('#gs-cands th[data-sort=\"width\"]').click(); true")
    ids = _visible_ids(page)
    assert [widths[i] for i in ids] == sorted((widths[i] for i in ids), reverse=True)
    page.eval("document.querySelector('#gs-cands th[data-sort=\"rank\"]').click(); true")
    assert _visible_ids(page) == by_rank
    # filters: by status, by code, and both cleared
    def choose(sel_id, value):
        page.eval(f"(() => {{ const s = document.getElementById('{sel_id}'); s.value = {json.dumps(value)};"
                  " s.dispatchEvent(new Event('change')); return true })()")

    choose("gs-filter-status", "not_evaluated")
    assert _visible_ids(page) == [3]
    assert page.eval("document.getElementById('gs-filter-count').textContent") == f"1 of {len(p.candidates)} shown"
    choose("gs-filter-status", "failed")
    failed = [e.candidate for e in p.grips if e.failures]
    assert sorted(_visible_ids(page)) == sorted(failed)
    choose("gs-filter-status", "")
    choose("gs-filter-code", "too_wide")
    assert sorted(_visible_ids(page)) == sorted(e.candidate for e in p.grips if "too_wide" in e.codes)
    choose("gs-filter-code", "")
    assert len(_visible_ids(page)) == len(p.candidates)
    # an unposed candidate's details say so, in words, not as a failure
    page.eval("document.querySelector('tr.cand[data-cid=\"3\"]').click(); true")
    page.wait_for("window.gripselect.state.grip === 3")
    details = page.eval("document.getElementById('gs-details').textContent")
    assert "not evaluated (best-first stopped)" in details and "not practical" not in details
    assert page.errors() == [] and page.requests(url) == []


@pytest.mark.extra("report")
def test_png_of_a_part_refused_by_both_devices_keeps_its_views_full_size(tmp_path):
    # no clamp and no grip: two lines of reasons and an empty clamp panel must not squash
    # the grasp view (a regression: the empty panel's text once shrank the plot area)
    from PIL import Image

    path = tmp_path / "wide.flat"
    path.write_text(box(10, 10, 10, name="wide"))  # 254 mm: wider than both CDWS devices open
    p = plan(path, gripper="cdws-gripper", vise="cdws-vise", rest_on="-z")
    assert p.selection.grip is None and p.selection.clamp is None
    img = np.asarray(Image.open(write_png(p, tmp_path / "w.png")).convert("RGB")).astype(int)  # 1600 × 760
    left = img[150:700, :800]  # the grasp view, below the title and reasons, above the legend
    drawn = np.argwhere((255 - left).sum(axis=2) > 30)
    height, width = drawn.max(axis=0) - drawn.min(axis=0)
    assert height > 350 and width > 450, (height, width)  # the scene fills its panel
    purple = np.array([int(PALETTE["refused"][i:i + 2], 16) for i in (1, 3, 5)])
    assert (np.abs(left - purple).sum(axis=2) < 90).sum() > 5000  # and the refused faces are drawn




@pytest.mark.extra("report")
def test_no_best_refused_when_the_device_has_practical_candidates(tmp_path, cube_plan):
    # practical grips, none selected (each interferes with the clamp: status no_grip, or
    # main's no_handover): the grip side must not show a failed candidate as the closest.
    # The selection is set by hand so that the test does not hang on one part's outcome.
    import dataclasses

    from PIL import Image

    p = dataclasses.replace(cube_plan, selection=dataclasses.replace(cube_plan.selection, grip=None, grip_pose=None,
                                                                     status="no_grip"))
    assert any(e.practical for e in p.grips) and any(e.failures for e in p.grips)
    assert view_model(p)["selection"]["refused"] == {"grip": None, "clamp": None}
    img = np.asarray(Image.open(write_png(p, tmp_path / "s.png")).convert("RGB")).astype(int)
    purple = np.array([int(PALETTE["refused"][i:i + 2], 16) for i in (1, 3, 5)])
    assert (np.abs(img - purple).sum(axis=2) < 40).sum() < 50  # nothing drawn as refused
