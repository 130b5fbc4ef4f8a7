#!/usr/bin/env python3
"""Render a ricemill report in headless Chromium and check it.

    python benchmarks/check_report_browser.py [REPORT.html] [--width 1366] [--screenshot PNG]

Without REPORT a report is built from synthetic inputs with a known answer
(``pipelines.synthetic``) into a temporary folder.  Checks, printed as a
table, exit status 1 if any fails:

* the page renders (the browser returns the DOM with the verdict in it);
* every <img> has loaded (complete, natural width > 0);
* nothing is wider than the window at ``--width`` px (document scroll width
  and every element's right edge);
* no resource was fetched from the network (Resource Timing entries) and the
  file references none (no http(s) src/href, no external script or style).

A full-page screenshot is written (default ``benchmarks/results/report_<width>.png``)
for a person to look at.  Needs ``chromium`` (Debian: ``apt-get install -y chromium``).
"""
from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking", "--no-first-run",
         "--disable-component-update", "--disable-sync", "--hide-scrollbars", "--mute-audio"]

PROBE = """
<script>
(function () {
  function run() {
    var w = window.innerWidth, imgs = Array.prototype.slice.call(document.images), wide = [];
    var all = document.body.getElementsByTagName('*');
    for (var i = 0; i < all.length; i++) {
      var r = all[i].getBoundingClientRect();
      if (r.right > w + 1) wide.push(all[i].tagName + (all[i].className ? '.' + all[i].className : '') +
                                      ' right=' + Math.round(r.right));
    }
    var res = performance.getEntriesByType('resource').map(function (e) { return e.name; })
      .filter(function (n) { return n.indexOf('data:') !== 0; });
    var out = {width: w, scrollWidth: document.documentElement.scrollWidth,
               scrollHeight: document.documentElement.scrollHeight,
               images: imgs.length,
               broken: imgs.filter(function (im) { return !(im.complete && im.naturalWidth > 0); })
                           .map(function (im) { return im.alt; }),
               wide: wide.slice(0, 20), resources: res,
               verdict: (document.querySelector('.verdict .mech') || {}).textContent || null};
    var pre = document.createElement('pre');
    pre.id = 'ricemill-probe';
    pre.textContent = JSON.stringify(out);
    document.body.appendChild(pre);
  }
  if (document.readyState === 'complete') run(); else window.addEventListener('load', run);
})();
</script>
"""


def chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        p = shutil.which(name)
        if p:
            return p
    return None


def static_check(html: str) -> list[str]:
    """Problems that make the file depend on anything outside itself."""
    bad = []
    for m in re.finditer(r'(?:src|href)\s*=\s*["\']([^"\']+)["\']', html, re.I):
        if not m.group(1).startswith(("data:", "#")):
            bad.append(f"external reference {m.group(1)[:80]}")
    if re.search(r"<script[^>]*\bsrc=", html, re.I):
        bad.append("external script")
    if re.search(r"<link[^>]*rel=[\"']?stylesheet", html, re.I):
        bad.append("external stylesheet")
    if re.search(r"@import|url\(\s*['\"]?https?:", html, re.I):
        bad.append("CSS fetches a URL")
    return bad


def probe(report: Path, width: int, exe: str, timeout: float = 120) -> dict:
    html = report.read_text(encoding="utf-8")
    with tempfile.TemporaryDirectory() as tmp:
        page = Path(tmp) / "probe.html"
        page.write_text(html.replace("</body>", PROBE + "</body>"), encoding="utf-8")
        cmd = [exe, *FLAGS, f"--user-data-dir={tmp}/profile", f"--window-size={width},900",
               "--virtual-time-budget=10000", "--dump-dom", page.as_uri()]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    m = re.search(r'<pre id="ricemill-probe">(.*?)</pre>', proc.stdout, re.S)
    if not m:
        tail = (proc.stderr or "").strip().splitlines()[-3:]
        raise RuntimeError(f"chromium returned no probe result (exit {proc.returncode}): {' | '.join(tail)}")
    import html as _h
    return json.loads(_h.unescape(m.group(1)))


def screenshot(report: Path, width: int, height: int, exe: str, dest: Path, timeout: float = 120) -> Path:
    dest.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [exe, *FLAGS, f"--user-data-dir={tmp}/profile", f"--window-size={width},{height}",
               "--virtual-time-budget=10000", f"--screenshot={dest}", report.resolve().as_uri()]
        subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    return dest


def build_synthetic(out: Path) -> Path:
    from pipelines import synthetic as S
    from pipelines.validate import Options, run
    b = S.whole_kernels(400)
    S.write_kernel_folder(out / "before", b)
    S.write_kernel_folder(out / "after", S.fragmented(b, 0.15))
    S.write_dem_sweep(out / "sweep")
    run(Options(before=out / "before", after=out / "after", dem=[out / "sweep"], out=out / "report"),
        log=lambda m: None)
    return out / "report" / "report.html"


def check(report: Path, width: int = 1366, shot: Path | None = None) -> tuple[bool, list]:
    exe = chromium()
    if exe is None:
        raise RuntimeError("chromium not found; install it (Debian: apt-get install -y chromium)")
    html = report.read_text(encoding="utf-8")
    rows = []
    st = static_check(html)
    rows.append(("self-contained file", not st, "; ".join(st) or "no external references"))
    p = probe(report, width, exe)
    rows.append(("renders", bool(p.get("verdict")), f"verdict shown: {p.get('verdict')}"))
    n_fig = html.count("<img ")
    rows.append(("every figure loads", p["images"] == n_fig and not p["broken"] and n_fig > 0,
                 f"{p['images'] - len(p['broken'])}/{n_fig} loaded" + (f"; broken: {p['broken']}" if p["broken"] else "")))
    rows.append((f"no overflow at {width} px", p["scrollWidth"] <= p["width"] and not p["wide"],
                 f"scroll width {p['scrollWidth']} px, window {p['width']} px"
                 + (f"; too wide: {p['wide'][:3]}" if p["wide"] else "")))
    rows.append(("no network fetch", not p["resources"], ", ".join(p["resources"][:3]) or "none"))
    if shot is not None:
        screenshot(report, width, min(int(p["scrollHeight"]) + 20, 16000), exe, shot)
        rows.append(("screenshot", shot.is_file(), str(shot)))
    return all(ok for _, ok, _ in rows), rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("report", nargs="?", type=Path)
    ap.add_argument("--width", type=int, default=1366)
    ap.add_argument("--screenshot", type=Path, default=None)
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        report = a.report
        if report is None:
            report = build_synthetic(Path(tmp))
        elif not report.is_file():
            print(f"check_report_browser: {report}: no such file", file=sys.stderr)
            return 2
        shot = a.screenshot or Path(__file__).parent / "results" / f"report_{a.width}.png"
        try:
            ok, rows = check(report, a.width, shot)
        except RuntimeError as exc:
            print(f"check_report_browser: {exc}", file=sys.stderr)
            return 2
    w = max(len(r[0]) for r in rows)
    for name, good, detail in rows:
        print(f"{name:<{w}}  {'ok  ' if good else 'FAIL'}  {detail}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
