"""How to open the page in Debian's headless Chromium (browser tests, the README screenshot).

Playwright drives the system browser (no browser download): ``executable_path=CHROMIUM``. The flags run it as
root without a sandbox and keep it off the network (this machine's network is closed; without them Chromium keeps
trying to reach its update and sync services). No SwiftShader flags: they make the page crawl.
"""

CHROMIUM = "/usr/bin/chromium"
"""Debian's ``chromium`` package."""

CHROMIUM_ARGS = (
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
)
"""Launch flags for headless runs."""
