"""Screenshot of the Rerun web viewer served by ``smcsim ... --serve`` (headless Chromium).

Needs Playwright and a Chromium binary, neither of which smcsim depends on:

    smcsim run cartpole-swingup --serve &      # prints the viewer's address
    python docs/screenshot.py URL docs/viewer-swingup.png --wait 25
"""

from __future__ import annotations

import argparse
import asyncio

from playwright.async_api import async_playwright

FLAGS = [
    "--no-sandbox",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--ignore-gpu-blocklist",
]


async def shoot(url: str, out: str, wait_s: float, chromium: str) -> None:
    async with async_playwright() as p:
        browser = await p.chromium.launch(executable_path=chromium, headless=True, args=FLAGS)
        page = await browser.new_page(viewport={"width": 1600, "height": 1000})
        await page.goto(url)
        await page.wait_for_timeout(wait_s * 1000)
        await page.screenshot(path=out)
        await browser.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("url")
    parser.add_argument("out")
    parser.add_argument("--wait", type=float, default=25.0, help="seconds to let it load")
    parser.add_argument("--chromium", default="/usr/bin/chromium")
    args = parser.parse_args()
    asyncio.run(shoot(args.url, args.out, args.wait, args.chromium))


if __name__ == "__main__":
    main()
