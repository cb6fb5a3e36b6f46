"""Drive the ``drake-teleop interactive`` page in a real headless browser (for the tests and
the latency benchmark).

Uses Debian's ``chromium`` and ``chromium-driver`` (``/usr/bin/chromium``,
``/usr/bin/chromedriver``) through selenium (the ``test`` extra); nothing is downloaded:
the driver's path is given, so selenium-manager never runs. Meshcat's controls are
dat.gui controllers in the page; the helpers here find a slider by its label and drag it
with the browser's own pointer events (W3C actions), as a person's mouse would, and record
when the page sent each new value.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")


class BrowserMissing(RuntimeError):
    """Chromium, its driver or selenium is not installed."""


def chromium(*, width: int = 1400, height: int = 900, timeout: float = 300.0):
    """A headless Chromium (selenium ``WebDriver``) of the given window size, whose
    scripts and page loads may take up to ``timeout`` seconds.

    Raises:
        BrowserMissing: selenium, ``/usr/bin/chromium`` or ``/usr/bin/chromedriver`` is
            missing (``apt-get install chromium chromium-driver``;
            ``pip install -e ".[test]"``).
    """
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.options import Options
        from selenium.webdriver.chrome.service import Service
    except ImportError as e:
        raise BrowserMissing(f"selenium is not installed (pip install -e '.[test]'): {e}") from e
    for path, package in ((CHROMIUM, "chromium"), (CHROMEDRIVER, "chromium-driver")):
        if not os.access(path, os.X_OK):
            raise BrowserMissing(f"{path} is missing: apt-get install -y {package}")
    options = Options()
    options.binary_location = str(CHROMIUM)
    for arg in (
        "--headless=new",
        "--no-sandbox",  # CI containers run as root
        "--disable-dev-shm-usage",
        f"--window-size={width},{height}",
        # WebGL without a GPU: Chromium's software renderer.
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
    ):
        options.add_argument(arg)
    driver = webdriver.Chrome(service=Service(executable_path=str(CHROMEDRIVER)), options=options)
    # A page starved of CPU (software WebGL on a loaded machine) can take long to answer:
    # scripts, page loads and the driver's own HTTP requests may all take ``timeout``.
    driver.command_executor.client_config.timeout = timeout
    driver.set_script_timeout(timeout)
    driver.set_page_load_timeout(timeout)
    return driver


def open_page(driver, url: str, *, control: str = "Stop", timeout: float = 60.0) -> None:
    """Loads the Meshcat page (unless it is open already), waits until the control
    labelled ``control`` arrived, and opens the controls panel."""
    if driver.current_url.rstrip("/") != url.rstrip("/"):
        driver.get(url)
    deadline = time.monotonic() + timeout
    script = "return typeof viewer !== 'undefined' && arguments[0] in viewer.gui_controllers"
    while not driver.execute_script(script, control):
        if time.monotonic() > deadline:
            raise TimeoutError(f"the page at {url} showed no {control!r} within {timeout} s")
        time.sleep(0.1)
    # The controls panel starts closed ("Open Controls"): open it as a person would (a
    # click event on that button).
    driver.execute_script(
        "if (viewer.gui.closed) document.querySelector('.dg.main > .close-button').click()"
    )
    if driver.execute_script("return viewer.gui.closed"):
        raise RuntimeError("the page's controls panel did not open")
    driver.execute_script("window.__drake_teleop_opened = true")
    # Fold the scene tree and the animation folders, so that the teleoperation controls
    # fit the panel without scrolling.
    driver.execute_script(
        "for (const f of ['Scene', 'Animations']) "
        "{ if (viewer.gui.__folders[f]) viewer.gui.__folders[f].close(); }"
    )


class PageReloaded(RuntimeError):
    """The page reloaded itself (Meshcat's page does when its websocket reconnects),
    losing the controls' state and the recorded changes."""


def check_not_reloaded(driver) -> None:
    """Raises :class:`PageReloaded` if the page reloaded since :func:`open_page`."""
    if not driver.execute_script("return window.__drake_teleop_opened === true"):
        raise PageReloaded("the Meshcat page reloaded (its websocket reconnected)")


def slider(driver, name: str):
    """The dat.gui slider bar (``div.slider``) of the control labelled ``name``."""
    bar = driver.execute_script(
        """
        const c = viewer.gui_controllers[arguments[0]];
        if (!c || !c.__background) return null;
        return c.__background;
        """,
        name,
    )
    if bar is None:
        raise KeyError(f"no slider labelled {name!r} in the page")
    return bar


def click_button(driver, name: str) -> None:
    """Clicks the page's button labelled ``name`` (a dat.gui function control) with a DOM
    click event on its row (the row may lie outside the visible part of the panel)."""
    clicked = driver.execute_script(
        """
        const c = viewer.gui_controllers[arguments[0]];
        if (!c) return false;
        (c.__button || c.__li).click();
        return true;
        """,
        name,
    )
    if not clicked:
        raise KeyError(f"no button labelled {name!r} in the page")


def throttle_rendering(driver, fps: float = 4.0) -> None:
    """Renders the 3D view at most ``fps`` times a second.

    Software WebGL (no GPU) redraws both robots on every animation frame and starves the
    page's event loop on a small machine, delaying the controls' messages; the controls
    and the websocket are untouched. :func:`screenshot` renders the latest scene first.
    """
    driver.execute_script(
        """
        if (viewer.__render_unthrottled) return;
        const render = viewer.render.bind(viewer);
        viewer.__render_unthrottled = render;
        let last = 0;
        viewer.render = function () {
            const now = performance.now();
            if (now - last >= 1000 / arguments[0]) { last = now; render(); }
        }.bind(null, arguments[0]);
        """,
        fps,
    )


def screenshot(driver, path) -> Path:
    """Renders the current scene and saves a PNG of the page to ``path``."""
    driver.execute_script(
        "window.scrollTo(0, 0); (viewer.__render_unthrottled || viewer.render.bind(viewer))()"
    )
    driver.save_screenshot(str(path))
    return Path(path)


def record_changes(driver, name: str) -> None:
    """From now on, record ``[wall time (s), value]`` each time the page sends the slider's
    value (wrapping its dat.gui ``onChange``, which sends the websocket message)."""
    driver.execute_script(
        """
        const name = arguments[0];
        const c = viewer.gui_controllers[name];
        const send = c.__onChange;
        window.__changes = window.__changes || {};
        window.__changes[name] = [];
        c.onChange(function (v) {
            window.__changes[name].push([(performance.timeOrigin + performance.now()) / 1e3, v]);
            return send.call(this, v);
        });
        """,
        name,
    )


def changes(driver, name: str) -> list[tuple[float, float]]:
    """The ``(wall time (s), value)`` records of :func:`record_changes`."""
    rows = driver.execute_script("return (window.__changes || {})[arguments[0]] || []", name)
    return [(float(t), float(v)) for t, v in rows]


def value(driver, name: str) -> float:
    """The slider's value as the page shows it."""
    return float(
        driver.execute_script("return viewer.gui_controllers[arguments[0]].getValue()", name)
    )


def _range(driver, name: str) -> tuple[float, float]:
    lo, hi = driver.execute_script(
        "const c = viewer.gui_controllers[arguments[0]]; return [c.__min, c.__max];", name
    )
    return float(lo), float(hi)


def press(driver, name: str):
    """Presses the mouse on the slider at its current value (the first half of a drag).

    Returns:
        ``(bar, x)``: the slider element and the pointer's offset from its centre (px).
    """
    # Deferred: selenium is a test extra, needed only once a browser is driven.
    from selenium.webdriver.common.action_chains import ActionChains

    bar = slider(driver, name)
    lo, hi = _range(driver, name)
    width = bar.size["width"]
    x = round((value(driver, name) - lo) / (hi - lo) * width - 0.5 * width)
    ActionChains(driver).move_to_element_with_offset(bar, x, 0).click_and_hold().perform()
    return bar, x


def drag_to(driver, name: str, target: float, grip, *, steps: int = 1, release: bool = True):
    """Moves the pressed pointer (``grip`` from :func:`press`) along the bar to ``target``
    in ``steps`` mouse moves, then releases it (unless ``release`` is False).

    Returns:
        The grip after the move.
    """
    # Deferred: selenium is a test extra, needed only once a browser is driven.
    from selenium.webdriver.common.action_chains import ActionChains

    _, x = grip
    bar = slider(driver, name)  # found again: the pointer stays pressed between actions
    lo, hi = _range(driver, name)
    width = bar.size["width"]
    x_goal = round((target - lo) / (hi - lo) * width - 0.5 * width)
    x_goal = max(min(x_goal, width // 2 - 1), -(width // 2) + 1)
    chain = ActionChains(driver, duration=20)
    dx_total = x_goal - x
    done = 0
    for k in range(1, steps + 1):
        dx = round(dx_total * k / steps) - done
        done += dx
        chain.move_by_offset(dx, 0)
    if release:
        chain.release()
    chain.perform()
    return bar, x_goal


__all__ = [
    "BrowserMissing",
    "PageReloaded",
    "check_not_reloaded",
    "changes",
    "click_button",
    "chromium",
    "drag_to",
    "open_page",
    "press",
    "record_changes",
    "screenshot",
    "slider",
    "throttle_rendering",
    "value",
]
