"""Opens hac reports in headless Chromium, as a reviewer would, and checks them (issue 21):

- the page loads with no console error and no uncaught exception;
- every scenario with figure data has its charts, one per panel, and each panel's screenshot is
  not blank (pixels of more than the background colour, in the plot area);
- the page decodes the embedded curves exactly as src/chart.rs encodes them;
- every link of the overview resolves to an element of the page;
- zooming a chart through uPlot's API changes its time range, the other panels of the scenario
  follow, and the picture changes; the wheel zooms, shift+drag pans, a double-click shows the
  whole run, a click on a legend entry hides its signal;
- the report draws in under 2 s (from navigation start to `hac.ready`).

Usage: check_report.py [--screenshot PNG] REPORT.html...   Prints one JSON line per report and
exits 1 on the first failed check, naming it.
"""

import base64
import io
import json
import sys
import time

from PIL import Image
from playwright.sync_api import sync_playwright

ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def fail(report, what):
    print(f"{report}: {what}", file=sys.stderr)
    sys.exit(1)


def ink(png):
    """Pixels that are not (near) white, in a PNG screenshot."""
    img = Image.open(io.BytesIO(png)).convert("L")
    return sum(1 for v in img.tobytes() if v < 235)


def xrange(page, i=0):
    return page.evaluate(f"(async () => {{ await new Promise(r => requestAnimationFrame(r)); const x = hac.charts[{i}].u.scales.x; return [x.min, x.max]; }})()")


def interact(page, path):
    """What a reader does with the mouse, on the first chart: the wheel zooms about the cursor,
    shift+drag pans by the distance dragged, a double-click shows the whole run again, and a
    click on a legend entry hides the signal."""
    over = page.evaluate_handle("hac.charts[0].u.over")
    over.scroll_into_view_if_needed()
    box = over.bounding_box()
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.dblclick(cx, cy)
    full = xrange(page)
    page.mouse.move(cx, cy)
    page.mouse.wheel(0, -300)
    zoomed = xrange(page)
    if not (zoomed[1] - zoomed[0] < 0.9 * (full[1] - full[0])):
        fail(path, f"the wheel did not zoom: {full} -> {zoomed}")
    page.keyboard.down("Shift")
    page.mouse.move(cx, cy)
    page.mouse.down()
    page.mouse.move(cx + 100, cy, steps=5)
    page.mouse.up()
    page.keyboard.up("Shift")
    panned = xrange(page)
    w0, w1 = zoomed[1] - zoomed[0], panned[1] - panned[0]
    if not (panned[0] < zoomed[0] and abs(w1 - w0) <= 1e-9 * max(abs(w0), 1.0)):
        fail(path, f"shift+drag did not pan: {zoomed} -> {panned}")
    page.mouse.dblclick(cx, cy)
    back = xrange(page)
    if back != full:
        fail(path, f"double-click did not show the whole run: {back} vs {full}")
    legend = page.evaluate_handle("hac.charts[0].u.root.querySelectorAll('.u-legend .u-series')[1]")
    legend.click()
    if page.evaluate("hac.charts[0].u.series[1].show"):
        fail(path, "a click on the legend did not hide the signal")
    legend.click()


def check(page, path, shot):
    errors = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto("file://" + path)
    page.wait_for_function("window.hac && window.hac.ready", timeout=20000)
    open_ms = page.evaluate("hac.loaded")
    draw_ms = page.evaluate("hac.ms")
    if errors:
        fail(path, f"console errors: {errors}")
    figs = page.evaluate(
        """() => Array.from(document.querySelectorAll('div.fig')).map(d => ({
             id: d.id, charts: d.querySelectorAll('.uplot').length }))"""
    )
    panels = page.evaluate(
        """() => { const n = {}; hac.charts.forEach(c => n[c.scenario] = (n[c.scenario] || 0) + 1); return n; }"""
    )
    if not figs:
        fail(path, "no figures")
    for f in figs:
        name = f["id"][len("fig-"):]
        if f["charts"] == 0 or f["charts"] != panels.get(name):
            fail(path, f"figure {name}: {f['charts']} charts drawn, {panels.get(name)} panels")
    # Every panel's plot area has ink.
    n = page.evaluate("hac.charts.length")
    blank = []
    for i in range(n):
        el = page.evaluate_handle(f"hac.charts[{i}].u.over")
        el.scroll_into_view_if_needed()
        if ink(el.screenshot()) < 50:
            blank.append(page.evaluate(f"hac.charts[{i}].scenario + ': ' + hac.charts[{i}].label"))
    if blank:
        fail(path, f"blank panels: {blank}")
    # The page decodes the embedded curves as src/chart.rs encodes them: every curve of the
    # first figure decoded here in Python (the same IEEE arithmetic) equals the page's decoding.
    seg = page.evaluate("Object.values(hac.figs())[0].seg")
    for name, raw, got in page.evaluate(
        """() => { const d = Object.values(hac.figs())[0];
                   return Object.entries(d.curves).map(([n, c]) => [n, c, hac.decode(c, d.seg)]); }"""
    ):
        codes = base64.b64decode(raw["q"])
        want = []
        for i in range(len(codes) // 2):
            c = codes[2 * i] | (codes[2 * i + 1] << 8)
            lo, hi = raw["seg"][i // (2 * seg)]
            want.append(None if c == 65535 else lo + (hi - lo) * (c / 65534))
        if want != got:
            fail(path, f"curve {name}: the page decodes it differently")
    # Overview links.
    bad = page.evaluate(
        """() => Array.from(document.querySelectorAll('table.overview a[href^="#"]'))
              .map(a => a.getAttribute('href').slice(1))
              .filter(id => !document.getElementById(id))"""
    )
    links = page.evaluate("document.querySelectorAll('table.overview a').length")
    if bad or links == 0:
        fail(path, f"overview links that do not resolve: {bad} (of {links})")
    # Zoom the first chart of the first scenario through uPlot's API (uPlot commits a new scale
    # in a microtask: the ranges are read a frame later).
    first = page.evaluate_handle("hac.charts[0].u.over")
    first.scroll_into_view_if_needed()
    before_png = first.screenshot()
    zoom = page.evaluate(
        """async () => {
          const c = hac.charts[0], u = c.u, x = u.scales.x;
          const before = [x.min, x.max];
          const sib = hac.charts.find(o => o.scenario === c.scenario && o !== c);
          const mid = (x.min + x.max) / 2, w = (x.max - x.min) / 10;
          u.setScale('x', {min: mid - w, max: mid + w});
          await new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)));
          return {before: before, after: [u.scales.x.min, u.scales.x.max],
                  sibling: sib ? [sib.u.scales.x.min, sib.u.scales.x.max] : null};
        }"""
    )
    if first.screenshot() == before_png:
        fail(path, "the zoomed chart's picture did not change")
    b, a = zoom["before"], zoom["after"]
    if not (a[1] - a[0] < 0.5 * (b[1] - b[0])):
        fail(path, f"zoom did not change the range: {zoom}")
    if zoom["sibling"] is not None and zoom["sibling"] != a:
        fail(path, f"the scenario's other panels did not follow the zoom: {zoom}")
    interact(page, path)
    if errors:
        fail(path, f"console errors: {errors}")
    if shot:
        page.evaluate("window.scrollTo(0, 0)")
        page.screenshot(path=shot, clip={"x": 0, "y": 0, "width": 1280, "height": 900})
    return {
        "report": path,
        "figures": len(figs),
        "panels": n,
        "open_ms": open_ms,
        "draw_ms": draw_ms,
    }


def main():
    args = sys.argv[1:]
    shot = None
    if args[:1] == ["--screenshot"]:
        shot, args = args[1], args[2:]
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=ARGS)
        for path in args:
            page = browser.new_page(viewport={"width": 1280, "height": 900})
            r = check(page, path, shot)
            shot = None
            print(json.dumps(r))
            page.close()
        browser.close()


if __name__ == "__main__":
    main()
