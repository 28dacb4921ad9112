"""The docs' screenshots of the app's pages, taken in Debian's Chromium (headless, through Playwright, from the
test extra) from a real server on a temporary SQLite file: ``scripts/screenshots [NAME ...] [--out docs/img]``.

Each screenshot is a function registered in :data:`SHOTS` by name, with the screen it is taken on (a desktop, the
whole page; or a phone, touch and all, its first screen: what a person sees before scrolling); it gets the running
server and a fresh browser page of that size, puts the app in the state it shows (through the pages, or the REST
API as a script would) and leaves the browser on the page to capture. Add a page's screenshot by registering one
more function.
:data:`CHROMIUM` and :data:`CHROMIUM_ARGS` are the browser the tests use too.
"""

from __future__ import annotations

import argparse
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import numpy as np

from app.config import ROOT
from core import users

from .local_server import Server

#: Debian's Chromium and the flags it runs headless with in a container (the browser tests launch it so too).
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
ADMIN_TOKEN = "screenshots-admin"


@dataclass(frozen=True)
class Screen:
    """Where a screenshot is taken: the viewport in CSS pixels, whether it is a phone (touch, a mobile browser,
    twice the pixels) and whether the whole page is captured or only its first screen (a page with a bar fixed
    at the foot of the screen, which a whole-page picture shows across the middle of the page)."""

    width: int
    height: int
    phone: bool = False
    whole_page: bool = True


#: A desktop screen (the docs' pictures) and a phone's (the size of a common one, 390 x 844 CSS pixels).
DESKTOP = Screen(1440, 1000)
DESKTOP_FIRST_SCREEN = Screen(1440, 1000, whole_page=False)
PHONE = Screen(390, 844, phone=True, whole_page=False)
#: The desktop's width and height, as the tests' browser uses it.
VIEWPORT = (DESKTOP.width, DESKTOP.height)
#: The maps are drawn: regions and tours (a path in view: a region outside the frame is an empty one), and the
#: land (fetched after the page, clipped on a first view).
MAP_DRAWN = ".folium-map.leaflet-container .leaflet-overlay-pane path >> visible=true"
LAND_DRAWN = ".folium-map.leaflet-container .leaflet-land-pane path"

#: name -> function(server, page) that leaves the page showing what to capture.
SHOTS: dict[str, Callable[[Server, Any], None]] = {}
#: name -> the screen its picture is taken on.
SCREENS: dict[str, Screen] = {}


def shot(
    name: str, screen: Screen = DESKTOP
) -> Callable[[Callable[[Server, Any], None]], Callable[[Server, Any], None]]:
    def register(fn: Callable[[Server, Any], None]) -> Callable[[Server, Any], None]:
        SHOTS[name] = fn
        SCREENS[name] = screen
        return fn

    return register


@shot("question", DESKTOP_FIRST_SCREEN)
def question_page(server: Server, page: Any) -> None:
    """The first question of a 5-question session on the 17 GBR zones with 2 robots."""
    page.goto(server.url + "/")
    page.check("input[name=scenario_id][value=gbr17]")
    page.fill("input[name=questions]", "5")
    page.click("[data-testid=start]")
    page.wait_for_selector("[data-testid=progress]")
    page.wait_for_selector(MAP_DRAWN)
    page.wait_for_selector(LAND_DRAWN, timeout=120_000)


@shot("result")
def result_page(server: Server, page: Any) -> None:
    """The result of that session after answering its questions by key (A each time)."""
    question_page(server, page)
    while page.locator("[data-testid=progress]").count():
        label = page.inner_text("[data-testid=progress]")
        page.keyboard.press("a")
        page.wait_for_function(
            "(label) => !document.querySelector('[data-testid=progress]') || "
            "document.querySelector('[data-testid=progress]').innerText !== label",
            arg=label,
        )
    page.wait_for_selector("[data-testid=result-title]")
    page.wait_for_selector(MAP_DRAWN)
    page.wait_for_selector(LAND_DRAWN, timeout=120_000)


@shot("question-phone", PHONE)
def question_phone(server: Server, page: Any) -> None:
    """The first question on a phone: plan A's map, the switch to plan B above it, the answers at the foot."""
    question_page(server, page)


@shot("result-phone", PHONE)
def result_phone(server: Server, page: Any) -> None:
    """The result on a phone, after the same answers as the desktop's."""
    result_page(server, page)


@shot("study-dashboard")
def study_dashboard(server: Server, page: Any) -> None:
    """A study on the demo scenario that eight simulated scientists (one per user type) have answered."""
    from app.simulate import participate, scenario_from_api

    admin = {"Authorization": f"Bearer {ADMIN_TOKEN}"}
    body = {"scenario_id": "demo", "questions": 4, "label": "Cairns reef survey: what should the fleet visit?"}
    made = httpx.post(f"{server.url}/api/v1/studies", json=body, headers=admin, timeout=60)
    made.raise_for_status()
    study = made.json()
    detail = httpx.get(f"{server.url}/api/v1/scenarios/demo", timeout=60).json()
    scen = scenario_from_api(detail, study["budgets_m"])
    rng = np.random.default_rng(7)
    for i, name in enumerate(sorted(users.USER_TYPES)):
        ut = users.USER_TYPES[name]
        participate(server.url, study["id"], users.design_weights(scen, ut.sigma, ut.p, rng), 4, 100 + i)
    page.goto(server.url + "/admin")
    page.fill("input[name=token]", ADMIN_TOKEN)
    page.click("button[type=submit]")
    page.goto(f"{server.url}/admin/studies/{study['id']}")
    page.wait_for_selector(MAP_DRAWN)
    page.wait_for_selector(LAND_DRAWN, timeout=120_000)


def take(names: list[str], out: Path) -> list[Path]:
    """Take the named screenshots into ``out`` (``<name>.png``: the whole page or its first screen, as its
    :class:`Screen` says); their paths."""
    from playwright.sync_api import sync_playwright

    if not CHROMIUM.is_file():
        raise SystemExit(f"Debian's chromium is needed at {CHROMIUM} (scripts/test installs it as root)")
    out.mkdir(parents=True, exist_ok=True)
    done = []
    with tempfile.TemporaryDirectory(prefix="tourpref-shots-") as tmp:
        env = {"TOURPREF_ADMIN_TOKEN": ADMIN_TOKEN, "TOURPREF_PREFETCH": "0", "TOURPREF_RATE_SESSIONS": "off"}
        server = Server(Path(tmp), env).start(timeout=300)
        try:
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
                try:
                    for name in names:
                        screen = SCREENS[name]
                        ctx = browser.new_context(
                            viewport={"width": screen.width, "height": screen.height},
                            is_mobile=screen.phone,
                            has_touch=screen.phone,
                            device_scale_factor=2 if screen.phone else 1,
                        )
                        page = ctx.new_page()
                        SHOTS[name](server, page)
                        path = out / f"{name}.png"
                        page.screenshot(path=str(path), full_page=screen.whole_page)
                        ctx.close()
                        done.append(path)
                finally:
                    browser.close()
        finally:
            server.stop()
    return done


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="scripts/screenshots", description=__doc__.split("\n\n")[0])
    p.add_argument("names", nargs="*", help=f"screenshots to take (default all: {', '.join(sorted(SHOTS))})")
    p.add_argument("--out", type=Path, default=ROOT / "docs" / "img", help="folder of the PNG files (docs/img)")
    args = p.parse_args(argv)
    unknown = [n for n in args.names if n not in SHOTS]
    if unknown:
        p.error(f"no screenshot named {', '.join(unknown)}; choose from {', '.join(sorted(SHOTS))}")
    for path in take(args.names or sorted(SHOTS), args.out):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
