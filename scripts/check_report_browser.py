"""Open the offline report in headless Chromium and check that every image really renders.

Needs: Debian's `chromium` (`apt-get install -y chromium`). Nothing is fetched: the page is loaded
from a file with networking blocked, so a resource that is not embedded would fail to load.
    python scripts/check_report_browser.py reports/report/index.html [--screenshot /tmp/report.png]
A copy of the page gets a small script that, after the load event, records in a data attribute
every <img> whose naturalWidth is 0 and every <video> in an error state; Chromium's --dump-dom
prints the resulting DOM. Exit status 0 when every image has naturalWidth > 0, 1 otherwise,
2 when Chromium is not installed.
"""

from __future__ import annotations

import argparse
import html
import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

PROBE = """<script>
window.addEventListener("load", function () {
  var imgs = Array.from(document.images), vids = Array.from(document.querySelectorAll("video"));
  var broken = imgs.filter(function (i) { return !(i.complete && i.naturalWidth > 0); })
                   .map(function (i) { return i.alt || "(no alt)"; });
  var vbad = vids.filter(function (v) { return v.error !== null; }).map(function (v) { return v.error.code; });
  document.body.setAttribute("data-imgcheck", JSON.stringify(
    {images: imgs.length, broken: broken, videos: vids.length, video_errors: vbad}));
});
</script>"""

FLAGS = ["--headless", "--disable-gpu", "--no-sandbox", "--no-first-run", "--disable-extensions",
         "--proxy-server=127.0.0.1:9", "--proxy-bypass-list=<-loopback>", "--virtual-time-budget=15000"]


def chromium() -> str | None:
    return next((p for p in (shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome")) if p), None)


def check(page: Path, screenshot: Path | None = None, timeout: float = 120.0) -> dict:
    """{'images', 'broken', 'videos', 'video_errors'} as the browser saw them."""
    exe = chromium()
    if exe is None:
        raise FileNotFoundError("chromium is not installed (apt-get install -y chromium)")
    text = page.read_text(encoding="utf-8")
    with tempfile.TemporaryDirectory() as tmp:
        probe = Path(tmp) / "probe.html"
        probe.write_text(text.replace("</body>", PROBE + "</body>", 1), encoding="utf-8")
        profile = ["--user-data-dir=" + str(Path(tmp) / "profile")]
        out = subprocess.run([exe, *FLAGS, *profile, "--dump-dom", probe.as_uri()], capture_output=True, text=True,
                             timeout=timeout)
        if screenshot is not None:
            subprocess.run([exe, *FLAGS, *profile, "--hide-scrollbars", "--window-size=1300,4000",
                            f"--screenshot={screenshot}", page.resolve().as_uri()],
                           capture_output=True, text=True, timeout=timeout)
    m = re.search(r'data-imgcheck="([^"]*)"', out.stdout)
    if m is None:
        raise RuntimeError(f"chromium did not run the probe (rc {out.returncode}): {out.stderr[-2000:]}")
    return json.loads(html.unescape(m.group(1)))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("page", type=Path, help="the report's index.html")
    ap.add_argument("--screenshot", type=Path, help="also save a full-width PNG screenshot here")
    args = ap.parse_args(argv)
    if chromium() is None:
        print("chromium is not installed (apt-get install -y chromium)", file=sys.stderr)
        return 2
    result = check(args.page, args.screenshot)
    print(json.dumps(result))
    return 0 if result["images"] and not result["broken"] else 1


if __name__ == "__main__":
    sys.exit(main())
