"""Rendering an HTML page to PNG in headless Chromium, for the export tests.

The command line is the one that renders WebGL offline on a machine without a GPU:
ANGLE on SwiftShader (``--use-gl=swiftshader`` gives a white image), a virtual time
budget so that the page's scripts and animation run before the screenshot, and a proxy
that does not exist so that any network access the page tried would fail.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import tempfile
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

#: Browsers tried, in order (Debian's package installs ``chromium``).
BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
#: Screenshot size [px]: small renders fast, large enough for a 2-link arm to cover
#: thousands of pixels.
WINDOW = (400, 300)
#: Virtual time [ms] the page runs before the screenshot: loads the viewer and plays a
#: 1 s animation to its end with margin (virtual time only passes while the page idles,
#: so it costs far less wall time).
VIRTUAL_TIME_MS = 2000
#: Wall-clock limit of one render [s]; far above the ~3 s a render takes on 2 busy cores.
TIMEOUT_S = 120


def find_browser() -> str | None:
    for name in BROWSERS:
        path = shutil.which(name)
        if path:
            return path
    return None


def _chromium(
    browser: str,
    page: str,
    extra: Sequence[str],
    *,
    window: tuple[int, int],
    what: str,
    budget_ms: int = VIRTUAL_TIME_MS,
) -> str:
    """Run headless ``browser`` on the ``page`` URL with the offline command line and
    ``extra`` arguments; return its standard output."""
    with tempfile.TemporaryDirectory(prefix="pdg-chromium-") as profile:
        args = [
            browser,
            "--headless=new",
            "--no-sandbox",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            "--no-first-run",
            "--hide-scrollbars",  # a long page's scrollbar would leave its width a fraction of a pixel per column
            "--proxy-server=http://127.0.0.1:9",  # nothing listens: no network
            f"--user-data-dir={profile}",
            f"--window-size={window[0]},{window[1]}",
            f"--virtual-time-budget={budget_ms}",
            *extra,
            page,
        ]
        proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
        try:
            out, err = proc.communicate(timeout=TIMEOUT_S)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)  # the browser and its helper processes
            proc.communicate()
            raise AssertionError(f"{browser} did not finish {what} in {TIMEOUT_S} s") from None
        finally:
            if proc.poll() is None:  # pragma: no cover
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
    if proc.returncode != 0:
        raise AssertionError(f"{browser} failed {what} (exit {proc.returncode}): {err.decode(errors='replace')[-800:]}")
    return out.decode(errors="replace")


def render(browser: str, html: Path, png: Path, *, window: tuple[int, int] = WINDOW, fragment: str = "") -> np.ndarray:
    """Screenshot ``html`` (opened from disk, with ``#fragment`` if given) into ``png``;
    return its pixels (H, W, 3)."""
    from PIL import Image

    url = Path(html).resolve().as_uri() + (f"#{fragment}" if fragment else "")
    _chromium(browser, url, [f"--screenshot={png}"], window=window, what=f"rendering {html}")
    if not png.is_file():
        raise AssertionError(f"{browser} wrote no screenshot of {html}")
    return np.asarray(Image.open(png).convert("RGB")).astype(int)


def dump_dom(browser: str, html: Path, *, window: tuple[int, int] = WINDOW, budget_ms: int = VIRTUAL_TIME_MS) -> str:
    """The document of ``html`` (opened from disk) serialized after its scripts ran for
    ``budget_ms`` of virtual time: what a page's script wrote into it."""
    return _chromium(
        browser,
        Path(html).resolve().as_uri(),
        ["--dump-dom"],
        window=window,
        what=f"loading {html}",
        budget_ms=budget_ms,
    )


#: Browser processes run at once: two cores, and SwiftShader keeps each busy.
PARALLEL = 2


def render_all(
    browser: str,
    pages: Sequence[tuple[Path, Path]],
    *,
    window: tuple[int, int] = WINDOW,
    fragments: Sequence[str] = (),
    windows: Sequence[tuple[int, int]] = (),
) -> list[np.ndarray]:
    """Render several pages concurrently (one browser process each), each with its
    fragment of ``fragments`` (none by default) and its window of ``windows`` (default:
    ``window`` for all)."""
    frags = list(fragments) or [""] * len(pages)
    sizes = list(windows) or [window] * len(pages)
    with ThreadPoolExecutor(max_workers=min(len(pages), PARALLEL)) as pool:
        return list(
            pool.map(lambda job: render(browser, *job[0], window=job[2], fragment=job[1]), zip(pages, frags, sizes))
        )
