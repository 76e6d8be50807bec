"""The page at ``/`` in Debian's headless Chromium, driven by Playwright (never a downloaded
browser): sign in, upload a part, see its plan finish, open its 3-D report."""

from __future__ import annotations

import shutil

import pytest

pytest.importorskip("fastapi", reason="the service tests need the [service] extra")
playwright_api = pytest.importorskip("playwright.sync_api", reason="the browser test needs playwright (the [service] extra)")

from service_support import CUBE, Server, make_token, migrate  # noqa: E402


def _chromium() -> str:
    for name in ("/usr/bin/chromium", shutil.which("chromium") or "", shutil.which("chromium-browser") or ""):
        if name and shutil.os.path.exists(name):
            return name
    msg = "headless Chromium is not installed (Debian: apt-get install chromium; `make test` does it as root)"
    print(msg)
    pytest.skip(msg)


def test_upload_plan_and_open_the_report_in_chromium(tmp_path):
    exe = _chromium()
    data = tmp_path / "data"
    migrate(data, None)
    token = make_token(data, None, "browser")
    server = Server(data, None, "--workers", "1")
    outside: list[str] = []
    try:
        with playwright_api.sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=exe, headless=True, args=["--no-sandbox"])
            try:
                page = browser.new_page()
                page.on("request", lambda req: None if req.url.startswith(server.base) or req.url.startswith(
                    ("data:", "blob:", "about:")) else outside.append(req.url))
                page.goto(server.base + "/")
                page.fill("#token", token)  # reads are private: the page asks for a token first
                page.click("#login")
                page.wait_for_selector("#upload-form")
                page.set_input_files("#file", str(CUBE))
                page.fill("#number", "BROWSER-1")
                page.select_option("#gripper", "cdws-gripper")
                page.select_option("#vise", "cdws-vise")
                page.fill("#rest_on", "f4")
                page.fill("#expose", "S2")
                page.click("#submit")
                page.wait_for_selector("#plans .status-done", timeout=180_000)  # the page reloads until done
                assert "BROWSER-1" in page.inner_text("#parts")
                page.click("#plans a.report")
                page.wait_for_selector("h1 .part-name", timeout=180_000)  # a drawing page reloads until drawn
                assert page.inner_text("h1 .part-name") == "Cuboid"
            finally:
                browser.close()
    finally:
        server.stop()
    assert outside == []  # no request left the machine
