"""Headless Chromium driven over the Chrome DevTools protocol (its websocket, with aiohttp's client).

    browser = Browser.launch(profile_dir)       # BrowserUnavailable(reason) when chromium is missing
    page = browser.new_page(url)
    page.wait_for("document.querySelectorAll('#devices tbody tr').length > 0", 10)
    page.click("#stop"); page.screenshot(path); browser.close()

Chromium runs with a fresh profile, no sandbox (containers), no GPU, and everything that would reach the
network switched off; its debugging port binds loopback.
"""
from __future__ import annotations

import asyncio
import base64
import itertools
import json
import shutil
import subprocess
import threading
import time
from pathlib import Path

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-default-apps", "--disable-extensions", "--mute-audio", "--window-size=1400,2200",
         "--remote-debugging-address=127.0.0.1", "--remote-debugging-port=0"]


class BrowserUnavailable(RuntimeError):
    pass


def find_chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


class Browser:
    def __init__(self, proc, ws_url: str) -> None:
        self.proc = proc
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._loop.run_forever, name="cdp", daemon=True)
        self._thread.start()
        self._ids = itertools.count(1)
        self._waiting: dict[int, asyncio.Future] = {}
        self._call(self._connect(ws_url))

    @classmethod
    def launch(cls, profile_dir: Path, timeout_s: float = 30.0) -> Browser:
        exe = find_chromium()
        if exe is None:
            raise BrowserUnavailable("chromium is not installed (Debian: apt-get install chromium)")
        profile_dir.mkdir(parents=True, exist_ok=True)
        proc = subprocess.Popen([exe, *FLAGS, f"--user-data-dir={profile_dir}", "about:blank"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        port_file = profile_dir / "DevToolsActivePort"
        end = time.monotonic() + timeout_s
        while not port_file.exists() or len(port_file.read_text().splitlines()) < 2:
            if proc.poll() is not None:
                raise BrowserUnavailable(f"chromium exited with status {proc.returncode} at start")
            if time.monotonic() > end:
                proc.kill()
                raise BrowserUnavailable(f"chromium did not open its debugging port within {timeout_s:g} s")
            time.sleep(0.05)
        port, path = port_file.read_text().splitlines()[:2]
        return cls(proc, f"ws://127.0.0.1:{port}{path}")

    # -- plumbing ------------------------------------------------------------------------------
    def _call(self, coro, timeout_s: float = 30.0):
        return asyncio.run_coroutine_threadsafe(coro, self._loop).result(timeout_s)

    async def _connect(self, ws_url: str) -> None:
        import aiohttp

        self._session = aiohttp.ClientSession()
        self._ws = await self._session.ws_connect(ws_url, max_msg_size=0)
        self._reader = asyncio.ensure_future(self._read())

    async def _read(self) -> None:
        async for msg in self._ws:
            data = json.loads(msg.data)
            fut = self._waiting.pop(data.get("id"), None)
            if fut is not None and not fut.done():
                fut.set_result(data)

    async def _send(self, method: str, params: dict | None, session: str | None) -> dict:
        mid = next(self._ids)
        fut = self._loop.create_future()
        self._waiting[mid] = fut
        msg = {"id": mid, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        await self._ws.send_str(json.dumps(msg))
        data = await fut
        if "error" in data:
            raise RuntimeError(f"CDP {method}: {data['error']}")
        return data.get("result", {})

    def send(self, method: str, params: dict | None = None, session: str | None = None, timeout_s: float = 30.0):
        return self._call(self._send(method, params, session), timeout_s)

    # -- pages ---------------------------------------------------------------------------------
    def new_page(self, url: str) -> Page:
        target = self.send("Target.createTarget", {"url": "about:blank"})["targetId"]
        session = self.send("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        page = Page(self, session, target)
        page.send("Page.enable")
        page.send("Runtime.enable")
        page.send("Emulation.setDeviceMetricsOverride", {"width": 1400, "height": 2200, "deviceScaleFactor": 1,
                                                         "mobile": False})
        page.send("Page.navigate", {"url": url})
        return page

    def close(self) -> None:
        try:
            self.send("Browser.close", timeout_s=5.0)
        except Exception:
            pass
        try:
            self._call(self._session.close(), 5.0)
        except Exception:
            pass
        self._loop.call_soon_threadsafe(self._loop.stop)
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(5)


class Page:
    def __init__(self, browser: Browser, session: str, target: str) -> None:
        self.browser, self.session, self.target = browser, session, target

    def send(self, method: str, params: dict | None = None, timeout_s: float = 30.0):
        return self.browser.send(method, params, self.session, timeout_s)

    def eval(self, expression: str):
        r = self.send("Runtime.evaluate", {"expression": expression, "returnByValue": True, "awaitPromise": True})
        if "exceptionDetails" in r:
            raise RuntimeError(f"page script failed: {r['exceptionDetails'].get('text')}: {expression[:120]}")
        return r["result"].get("value")

    def wait_for(self, expression: str, timeout_s: float = 10.0, poll_s: float = 0.05):
        end = time.monotonic() + timeout_s
        while True:
            value = self.eval(expression)
            if value:
                return value
            if time.monotonic() > end:
                raise AssertionError(f"page: not true within {timeout_s:g} s: {expression}")
            time.sleep(poll_s)

    def click(self, selector: str) -> None:
        """A real mouse click (pressed and released) at the centre of the element."""
        box = self.eval(f"(() => {{ const r = document.querySelector({json.dumps(selector)}).getBoundingClientRect();"
                        f" return [r.x + r.width / 2, r.y + r.height / 2]; }})()")
        for kind in ("mousePressed", "mouseReleased"):
            self.send("Input.dispatchMouseEvent", {"type": kind, "x": box[0], "y": box[1], "button": "left",
                                                   "clickCount": 1})

    def screenshot(self, path: Path) -> Path:
        data = self.send("Page.captureScreenshot", {"format": "png", "captureBeyondViewport": False})["data"]
        path.write_bytes(base64.b64decode(data))
        return path

    def close(self) -> None:
        self.browser.send("Target.closeTarget", {"targetId": self.target})
