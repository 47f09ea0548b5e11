"""The report pages in a real browser: headless Chromium loads every index.html that ``mlflc plot``
writes, decodes every image and fetches every link.

The folder is served on 127.0.0.1 by ``http.server``; a page of the same origin opens each
report page in a frame, scrolls to each image (they load lazily, as a reader scrolls), waits
until it has loaded or failed and reads its decoded size, fetches each link, and writes what
it found into its DOM, which Chromium prints (``--dump-dom``). Skipped where no Chromium is
installed (``.ci/run`` installs it).
"""

import functools
import html
import http.server
import json
import re
import shutil
import subprocess
import threading
from pathlib import Path

import pytest
from PIL import Image

from conftest import PAPER, invoke
from plot_helpers import DPI, make_run

CHROMIUM = next((path for name in ("chromium", "chromium-browser") if (path := shutil.which(name))), None)
pytestmark = [
    pytest.mark.end_to_end,
    pytest.mark.skipif(
        CHROMIUM is None, reason="no chromium on the PATH (Debian: apt-get install -y chromium; .ci/run installs it)"
    ),
]

#: Opens each page in turn and reports, per page, every image's decoded size and every link's fetch.
CHECKER = """<!DOCTYPE html>
<html><head><meta charset="utf-8"></head><body>
<pre id="report">pending</pre>
<iframe id="page" style="width: 1300px; height: 900px"></iframe>
<script>
const pages = PAGES;
const frame = document.getElementById("page");
function openPage(url) {
  return new Promise((resolve) => { frame.onload = () => resolve(frame.contentDocument); frame.src = url; });
}
function settled(img) {
  return new Promise((resolve) => {
    if (img.complete) { resolve(); return; }  // loaded, or broken
    img.addEventListener("load", () => resolve());
    img.addEventListener("error", () => resolve());
  });
}
async function check(url) {
  const doc = await openPage(url);
  const found = {url: url, title: doc.title, images: [], links: []};
  for (const img of doc.querySelectorAll("img")) {
    img.scrollIntoView();
    await settled(img);
    found.images.push({src: img.getAttribute("src"), width: img.naturalWidth, height: img.naturalHeight});
  }
  for (const a of doc.querySelectorAll("a[href]")) {
    const href = a.getAttribute("href");
    if (href.startsWith("#")) {
      found.links.push({href: href, ok: doc.getElementById(href.slice(1)) !== null});
      continue;
    }
    try {
      const response = await fetch(a.href);
      const body = await response.arrayBuffer();
      found.links.push({href: href, ok: response.ok && body.byteLength > 0, status: response.status});
    } catch (error) {
      found.links.push({href: href, ok: false, status: String(error)});
    }
  }
  return found;
}
(async () => {
  const results = [];
  for (const url of pages) { results.push(await check(url)); }
  document.getElementById("report").textContent = JSON.stringify(results);
})();
</script></body></html>
"""


class QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


@pytest.fixture
def served(tmp_path):
    """(root folder, base URL) of a local HTTP server on a free port."""
    handler = functools.partial(QuietHandler, directory=str(tmp_path))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield tmp_path, f"http://127.0.0.1:{server.server_address[1]}"
    server.shutdown()
    server.server_close()


def browse(root: Path, base: str, pages: list[str]) -> list[dict]:
    """What the checker page found on ``pages`` (paths below ``root``), read from Chromium's DOM."""
    (root / "checker.html").write_text(CHECKER.replace("PAGES", json.dumps([f"{base}/{p}" for p in pages])))
    command = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        f"--user-data-dir={root / 'chromium-profile'}",
        "--window-size=1400,1000",
        # Virtual time runs only while nothing is loading, so the checks finish well within it.
        "--virtual-time-budget=60000",
        "--dump-dom",
        f"{base}/checker.html",
    ]
    # The timeout only guards against a hung browser; it is no speed requirement.
    out = subprocess.run(command, capture_output=True, text=True, timeout=300)
    report = re.search(r'<pre id="report">(.*?)</pre>', out.stdout, re.DOTALL)
    assert report, f"no report in Chromium's DOM (exit {out.returncode}): {out.stderr[-2000:]}"
    text = html.unescape(report.group(1))
    assert text != "pending", "the checks did not finish"
    return json.loads(text)


def test_every_image_and_link_of_the_report_loads_in_chromium(served):
    root, base = served
    runs = [make_run(root / "runs", PAPER / f"table2_pole_{p}.yaml") for p in ("0.2", "1.0")]
    report = root / "report"
    result = invoke("plot", *runs, "--kind", "all", "--kind", "animate", "--out", report, "--dpi", DPI, "--json")
    assert result.exit_code == 0, result.output
    pages = [Path(p) for p in json.loads(result.stdout) if p.endswith("index.html")]
    assert len(pages) == 3
    found = browse(root, base, [p.relative_to(root).as_posix() for p in pages])
    for page, seen in zip(pages, found):
        # Every image on the page decoded at the size of the file it names.
        on_page = re.findall(r"<img src='([^']+)'", page.read_text(encoding="utf-8"))
        assert [i["src"] for i in seen["images"]] == on_page and on_page
        for image in seen["images"]:
            with Image.open(page.parent / image["src"]) as file:
                assert (image["width"], image["height"]) == file.size, (page, image)
        # Every link loads (or, in the page, has its target).
        assert seen["links"] and all(link["ok"] for link in seen["links"]), (page, seen["links"])
    run_pages = [seen for seen in found if "animate.gif" in {i["src"] for i in seen["images"]}]
    assert len(run_pages) == 2  # each run's page shows its animation
