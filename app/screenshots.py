"""Screenshots of the pages for docs/app.md: ``python -m app.screenshots [--out docs/img]`` (or
``scripts/screenshots``) starts the real server on a temporary SQLite file, walks a session in Debian's
headless Chromium (through Playwright, from the test extra) and writes one PNG per entry of :data:`PAGES`.

To add a page, write a function that takes the Playwright page and the server's URL, leaves the browser on
the page to show, and add it to :data:`PAGES` with the file name; entries run in order in one browser tab,
so a later one starts where the one before left off. :data:`CHROMIUM` and :data:`CHROMIUM_ARGS` are the
browser the tests use too.
"""

from __future__ import annotations

import argparse
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .config import ROOT
from .local_server import Server

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
#: A desktop screen (the docs' pictures): width, height.
VIEWPORT = (1440, 1000)


def question_page(page: Any, url: str) -> None:
    """The first question of a 5-question session on the 17 GBR zones with 2 robots."""
    page.goto(url + "/")
    page.check("input[name=scenario_id][value=gbr17]")
    page.fill("input[name=questions]", "5")
    page.click("[data-testid=start]")
    page.wait_for_selector("[data-testid=progress]")
    page.wait_for_selector(".folium-map.leaflet-container .leaflet-overlay-pane path")


def result_page(page: Any, url: str) -> None:
    """The result after answering the session's questions by key (A each time)."""
    while page.locator("[data-testid=progress]").count():
        label = page.inner_text("[data-testid=progress]")
        page.keyboard.press("a")
        page.wait_for_function(
            "(label) => !document.querySelector('[data-testid=progress]') || "
            "document.querySelector('[data-testid=progress]').innerText !== label",
            arg=label,
        )
    page.wait_for_selector("[data-testid=result-title]")
    page.wait_for_selector(".folium-map.leaflet-container .leaflet-overlay-pane path")


#: (file name without ``.png``, what leaves the browser on that page), in order.
PAGES: list[tuple[str, Callable[[Any, str], None]]] = [
    ("question", question_page),
    ("result", result_page),
]


def take(out: Path) -> list[Path]:
    """Every page of :data:`PAGES` as ``out/<name>.png``; returns the files written."""
    from playwright.sync_api import sync_playwright

    if not CHROMIUM.is_file():
        raise SystemExit(f"Debian's chromium is needed at {CHROMIUM} (scripts/test installs it as root)")
    out.mkdir(parents=True, exist_ok=True)
    written = []
    with tempfile.TemporaryDirectory() as data, sync_playwright() as p:
        server = Server(Path(data)).start()
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        try:
            page = browser.new_page(viewport={"width": VIEWPORT[0], "height": VIEWPORT[1]})
            for name, go in PAGES:
                go(page, server.url)
                path = out / f"{name}.png"
                page.screenshot(path=str(path), full_page=False)
                written.append(path)
        finally:
            browser.close()
            server.stop()
    return written


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m app.screenshots", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "img", help="folder of the PNGs (docs/img)")
    args = ap.parse_args(argv)
    for path in take(args.out):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
