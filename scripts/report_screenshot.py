"""A screenshot of a generated report in headless Chromium (`make figures` puts two of the
default report in docs/figures/).

    .venv/bin/python scripts/report_screenshot.py REPORT_DIR OUT.png [--section ID]
        [--width PX] [--height PX]

`--section` shoots the element of that id alone (a section, or a figure: ``fig-survival``),
with the report's style. Needs the `chromium` package (Debian: apt install chromium).
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("report", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--section", default=None)
    ap.add_argument("--width", type=int, default=1200)
    ap.add_argument("--height", type=int, default=1400)
    args = ap.parse_args(argv)
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        sys.exit("report_screenshot: chromium is not installed (Debian package 'chromium')")
    page = (args.report / "index.html").resolve()
    if not page.is_file():
        sys.exit(f"report_screenshot: {page}: no report")
    shot_page = page
    if args.section:  # a page of that element alone, with the report's style
        import re

        text = page.read_text()
        m = re.search(rf"<(figure|section) id='{re.escape(args.section)}'.*?</\1>", text, re.S)
        if m is None:
            sys.exit(f"report_screenshot: {page}: no element with id {args.section!r}")
        style = re.search(r"<style>.*?</style>", text, re.S)
        shot_page = page.with_name(".screenshot.html")
        shot_page.write_text(
            "<!doctype html><html><head><meta charset='utf-8'>"
            + (style.group(0) if style else "")
            + "</head><body>"
            + m.group(0)
            + "</body></html>"
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    cmd = [
        browser,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--hide-scrollbars",
        f"--window-size={args.width},{args.height}",
        f"--screenshot={args.out.resolve()}",
        shot_page.as_uri(),
    ]
    try:
        subprocess.run(cmd, check=True, capture_output=True, timeout=120)
    finally:
        if shot_page != page:
            shot_page.unlink(missing_ok=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
