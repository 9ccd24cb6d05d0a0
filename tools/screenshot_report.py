#!/usr/bin/env python3
"""Make the README's screenshot of report.html (docs/report.png).

Runs ``pdg reproduce planar6 --html`` into a temporary directory, opens its
``report.html`` in headless Chromium (offline, as the browser tests do: tests/browser.py)
paused at one moment of the runs, and writes the top of the page (the four animations,
the clock, the first tables) as a small palette PNG.

    python tools/screenshot_report.py                 # writes docs/report.png
    python tools/screenshot_report.py --at 0.8 --out /tmp/report.png
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: Browser window [px]: four panels in one row, the page's full width.
WINDOW = (1400, 900)
#: Rows kept from the top of the page [px]: the heading, the panels, the clock and the
#: start of the report's tables.
HEIGHT = 640
#: Colours of the palette PNG: the page is flat colours and shaded arms; 128 keep it
#: well under 300 kB.
COLOURS = 128


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiment", default="planar6", help="the study to reproduce (default planar6)")
    parser.add_argument("--at", type=float, default=0.6, help="time of the runs shown [s] (default 0.6)")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "report.png", help="PNG written")
    args = parser.parse_args(argv)
    sys.path.insert(0, str(ROOT / "tests"))
    import browser  # tests/browser.py: the offline Chromium command line
    from PIL import Image

    chromium = browser.find_browser()
    if chromium is None:
        print(f"no headless browser (tried {', '.join(browser.BROWSERS)}); install chromium", file=sys.stderr)
        return 1
    with tempfile.TemporaryDirectory(prefix="pdg-screenshot-") as tmp:
        out = Path(tmp) / "report"
        subprocess.run(
            [sys.executable, "-m", "pdg_pin", "reproduce", args.experiment, "--out", str(out), "--html", "--quiet"],
            check=True,
            cwd=ROOT,
        )
        png = Path(tmp) / "page.png"
        browser.render(chromium, out / "report.html", png, window=WINDOW, fragment=f"t={args.at:g}")
        page = Image.open(png).convert("RGB").crop((0, 0, WINDOW[0], HEIGHT))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    page.quantize(colors=COLOURS, method=Image.Quantize.MEDIANCUT).save(args.out, optimize=True)
    print(f"wrote {args.out} ({args.out.stat().st_size / 1e3:.0f} kB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
