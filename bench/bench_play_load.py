"""Time to the first playable board of /play/ and its page weight, on a desktop profile and
on a phone profile (Chromium with 4x CPU throttling and DevTools' "Fast 3G" network), cold
and warm cache, in the same run (not a test).

    python bench/bench_play_load.py [--runs 3] [--port 0]

It builds a production-like server of its own: a scratch SQLite database with the demo
data, ``collectstatic`` (hashed names, compressed by WhiteNoise), ``DJANGO_ENV=production``
served by gunicorn on a free loopback port (HTTP: ``DJANGO_SECURE_SSL_REDIRECT=0``; the
browser treats ``localhost`` as a secure origin, so the secure cookies work), Redis
``REDIS_URL`` (default ``redis://127.0.0.1:6379/13``). Chromium (``CHROMIUM_PATH``, default
the system one) signs in as the demo worker and opens /play/ ``--runs`` times per profile;
the page marks ``first-board`` when the board is drawn and playable, and the script reads
that mark (milliseconds since navigation start) and sums the bytes the network delivered.

Goal (issue 15): the first playable board within 1.5 s on the phone profile. The desktop
profile is the peer measured in the same run.
"""

from __future__ import annotations

import argparse
import os
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
VERBOSE = "--verbose" in sys.argv
FAST_3G = {
    "offline": False,
    "latency": 562.5,
    "downloadThroughput": 180_000,
    "uploadThroughput": 84_375,
}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _server(tmp: Path, port: int) -> tuple[subprocess.Popen, dict[str, str]]:
    env = {
        **os.environ,
        "DJANGO_ENV": "production",
        "DJANGO_SECRET_KEY": "bench-" + os.urandom(24).hex(),
        "DJANGO_ALLOWED_HOSTS": "localhost,127.0.0.1",
        "DJANGO_SECURE_SSL_REDIRECT": "0",
        "DATABASE_URL": f"sqlite:///{tmp / 'bench.sqlite3'}",
        "REDIS_URL": os.environ.get("BENCH_REDIS_URL", "redis://127.0.0.1:6379/13"),
        "STATIC_ROOT": str(tmp / "static"),
        "SERVE_MEDIA": "1",
        "MEDIA_ROOT": str(tmp / "media"),
    }
    py = sys.executable
    for args in (
        ["migrate", "--noinput", "-v0"],
        ["load_demo", "--force"],
        ["collectstatic", "--noinput", "-v0"],
    ):
        subprocess.run([py, "manage.py", *args], cwd=ROOT, env=env, check=True, capture_output=True)
    proc = subprocess.Popen(
        [py, "-m", "gunicorn", "crowdplatform.wsgi", "-b", f"127.0.0.1:{port}", "-w", "2"],
        cwd=ROOT,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    for _ in range(100):
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
            return proc, env
        except OSError:
            time.sleep(0.1)
    proc.kill()
    raise SystemExit("gunicorn did not start: " + (proc.stderr.read() or b"").decode()[-2000:])


def _measure(browser, base: str, profile: str, runs: int) -> dict[str, list[float]]:
    phone = profile == "phone"
    context = browser.new_context(
        base_url=base,
        viewport={"width": 390, "height": 844} if phone else {"width": 1280, "height": 900},
        has_touch=phone,
        is_mobile=phone,
        device_scale_factor=2 if phone else 1,
    )
    page = context.new_page()
    page.goto("/accounts/login/")
    page.fill("input[name=username]", "worker")
    page.fill("input[name=password]", "worker-demo-2026")
    page.click("button[type=submit]")
    page.wait_for_selector("form[action='/accounts/logout/']")
    cdp = context.new_cdp_session(page)
    cdp.send("Network.enable")
    if phone:
        cdp.send("Emulation.setCPUThrottlingRate", {"rate": 4})
        cdp.send("Network.emulateNetworkConditions", FAST_3G)
    received = {"bytes": 0}
    urls: dict[str, str] = {}
    sizes: dict[str, float] = {}

    def finished(event):
        received["bytes"] += event["encodedDataLength"]
        sizes[urls.get(event["requestId"], "?")] = event["encodedDataLength"] / 1024

    cdp.on(
        "Network.requestWillBeSent", lambda e: urls.__setitem__(e["requestId"], e["request"]["url"])
    )
    cdp.on("Network.loadingFinished", finished)
    out: dict[str, list[float]] = {"cold_ms": [], "warm_ms": [], "cold_kb": [], "warm_kb": []}
    for _ in range(runs):
        for cache in ("cold", "warm"):
            if cache == "cold":
                cdp.send("Network.clearBrowserCache")
            received["bytes"] = 0
            sizes.clear()
            page.goto("/play/", wait_until="commit")
            page.wait_for_function(
                "performance.getEntriesByName('first-board').length > 0", timeout=60_000
            )
            ms = page.evaluate("performance.getEntriesByName('first-board')[0].startTime")
            page.wait_for_load_state("networkidle")
            out[f"{cache}_ms"].append(ms)
            out[f"{cache}_kb"].append(received["bytes"] / 1024)
    context.close()
    if VERBOSE:
        for url, kb in sorted(sizes.items(), key=lambda kv: -kv[1]):
            print(f"  {profile}: {kb:7.1f} KB  {url.split('localhost:')[-1][:90]}")
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--port", type=int, default=0)
    parser.add_argument("--verbose", action="store_true", help="list what the last load fetched")
    args = parser.parse_args()
    chromium = os.environ.get("CHROMIUM_PATH") or shutil.which("chromium")
    if not chromium:
        print("no Chromium (apt-get install chromium): skipped")
        return 0
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        print("playwright is not installed (pip install -e '.[dev]'): skipped")
        return 0
    tmp = Path(tempfile.mkdtemp(prefix="bench-play-"))
    port = args.port or _free_port()
    proc, _env = _server(tmp, port)
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(
                executable_path=chromium,
                headless=True,
                args=["--no-sandbox", "--disable-gpu", "--disable-background-networking"],
            )
            results = {
                p: _measure(browser, f"http://localhost:{port}", p, args.runs)
                for p in ("desktop", "phone")
            }
            browser.close()
    finally:
        proc.terminate()
        proc.wait(timeout=10)
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"/play/ first playable board, median of {args.runs} (gunicorn, production static files)")
    print(f"{'profile':<34}{'cold ms':>9}{'warm ms':>9}{'cold KB':>9}{'warm KB':>9}")
    names = {"desktop": "desktop (no throttling)", "phone": "phone (4x CPU, Fast 3G)"}
    for profile, r in results.items():
        print(
            f"{names[profile]:<34}"
            f"{statistics.median(r['cold_ms']):>9.0f}{statistics.median(r['warm_ms']):>9.0f}"
            f"{statistics.median(r['cold_kb']):>9.0f}{statistics.median(r['warm_kb']):>9.0f}"
        )
    phone_cold = statistics.median(results["phone"]["cold_ms"])
    desktop_cold = statistics.median(results["desktop"]["cold_ms"])
    print(f"phone / desktop, cold: {phone_cold / desktop_cold:.1f}x; goal: phone cold <= 1500 ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
