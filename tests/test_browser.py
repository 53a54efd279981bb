"""The explorer in a real browser: JupyterLab and the case explorer in headless Chromium, judged by screenshots.

A Jupyter server (``jupyter lab`` from this interpreter's environment, localhost, a fixed token, a temporary
notebook folder, settings and run cache) and Chromium driven by Selenium (Debian's ``chromium`` and
``chromium-driver``: ``make test`` installs them). The notebook test opens a notebook in JupyterLab, runs its
cell (Shift+Enter) that shows ``explore(result)`` of a small run, and drags the time slider and the plane's
slider with the mouse; the app test serves ``cpsph explore CASE --port P``, sets n, clicks Run and waits for
the run's view and its point on the speed-accuracy chart, then switches its field and time. The 3-D views
are judged on the part's own pixels (tests/pixels.py): with the explorer's *part only* on (no colour bar,
text or widgets) every non-white pixel is the part; it counts as drawn when it covers a share of the view
and shows a colour map, as changed when the mean absolute difference over its pixels passes a threshold
(tests/test_view_checks.py shows both failing on a frozen clip and on a blank part).

Screenshots: ``build/browser/`` (test artifacts; one of each is copied by hand into ``gallery/``). The
tests carry the ``browser`` marker and skip when Chromium, its driver, Selenium or JupyterLab is absent.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
import warnings
from pathlib import Path

import numpy as np
import pytest
from pixels import image, part_changed, part_drawn, part_mask

ROOT = Path(__file__).resolve().parents[1]
ARTIFACTS = ROOT / "build" / "browser"
CHROMIUM = next((p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None)
CHROMEDRIVER = shutil.which("chromedriver")
TOKEN = "cpsph-browser-test"
BIN = Path(sys.executable).parent

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(CHROMIUM is None or CHROMEDRIVER is None, reason="chromium / chromedriver not installed"),
]

# the 3-D views are judged on the part's own pixels (tests/pixels.py): the view drawn with its *part only*
# control on (no colour bar, text, outline or widgets), where every pixel that is not white background is
# the part; tests/test_view_checks.py shows each check failing on a frozen clip and on a blank part
MIN_CHANGE = 1.0  # mean |difference| (0-255) between two screenshots of a plot that count as different


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def log_tail(path: Path, n: int = 3000) -> str:
    return path.read_text(errors="replace")[-n:] if path.exists() else ""


def wait_http(url: str, proc: subprocess.Popen, log: Path, timeout: float):
    """Poll ``url`` until it answers 200; fail with the server's log if it exits or the time runs out."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if proc.poll() is not None:
            pytest.fail(f"server exited with {proc.returncode}:\n{log_tail(log)}")
        try:
            with urllib.request.urlopen(url, timeout=2) as r:
                if r.status == 200:
                    return
        except OSError:
            pass
        time.sleep(0.25)
    pytest.fail(f"no answer from {url} in {timeout:.0f} s:\n{log_tail(log)}")


def api(url: str, path: str, body: dict | None = None) -> dict:
    """A Jupyter server REST call with the token (GET, or POST of ``body``)."""
    data = None if body is None else json.dumps(body).encode()
    request = urllib.request.Request(f"{url}{path}", data=data, headers={"Authorization": f"token {TOKEN}"})
    with urllib.request.urlopen(request, timeout=30) as r:
        return json.loads(r.read())


def start_kernel(url: str, notebook: str) -> str:
    """The notebook's session and kernel, started through the REST API (the call returns once the kernel
    runs): the page then joins a running kernel. A page that starts the kernel itself races jupyter_server:
    its first websocket can get a 500 while the kernel is starting, and ipywidgets' messages around the
    reconnection can be lost ("Error displaying widget: model not found"; seen here once in three runs)."""
    session = api(url, "/api/sessions", {"path": notebook, "name": notebook, "type": "notebook",
                                         "kernel": {"name": "python3"}})  # fmt: skip
    kernel = session["kernel"]["id"]
    assert api(url, f"/api/kernels/{kernel}")["id"] == kernel
    return kernel


def stop(proc: subprocess.Popen):
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)


def server_env(tmp: Path) -> dict:
    """The servers' environment: a private run cache, interactive (not headless) views, no user settings."""
    env = {**os.environ, "CPSPH_CACHE": str(tmp / "cache"), "JUPYTER_RUNTIME_DIR": str(tmp / "runtime")}
    env.pop("CPSPH_HEADLESS", None)
    env["PATH"] = f"{BIN}{os.pathsep}{env.get('PATH', '')}"
    return env


def lab_settings(folder: Path):
    """JupyterLab user settings: start the notebook's kernel without asking, and no news or update pop-ups."""
    settings = {
        "@jupyterlab/notebook-extension/tracker": {"autoStartDefaultKernel": True},
        "@jupyterlab/apputils-extension/notification": {"fetchNews": "false", "checkForUpdates": False},
    }
    for name, values in settings.items():
        path = folder / f"{name}.jupyterlab-settings"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(values))


@pytest.fixture(scope="module")
def jupyter(tmp_path_factory):
    """A JupyterLab server on 127.0.0.1: ``{"url", "root", "log"}``; stopped (and its kernels) at the end."""
    pytest.importorskip("jupyterlab")
    from jupyter_client.kernelspec import KernelSpecManager

    spec = KernelSpecManager().get_kernel_spec("python3")  # "python" resolves to this environment's (PATH below)
    if Path(spec.argv[0]).resolve() != Path(sys.executable).resolve() and spec.argv[0] not in ("python", "python3"):
        pytest.skip(f"the python3 kernel runs {spec.argv[0]}, not this interpreter (make test installs it)")
    tmp = tmp_path_factory.mktemp("jupyter")
    root = tmp / "notebooks"
    root.mkdir()
    lab_settings(tmp / "settings")
    env = server_env(tmp)
    env.update(JUPYTERLAB_SETTINGS_DIR=str(tmp / "settings"), JUPYTERLAB_WORKSPACES_DIR=str(tmp / "workspaces"))
    port, log = free_port(), tmp / "jupyter.log"
    cmd = [sys.executable, "-m", "jupyterlab", "--no-browser", "--allow-root", "--ip=127.0.0.1", f"--port={port}",
           f"--IdentityProvider.token={TOKEN}", f"--ServerApp.root_dir={root}", "--ServerApp.port_retries=0",
           "--LabApp.news_url=", "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate"]  # fmt: skip
    with open(log, "w") as out:
        proc = subprocess.Popen(cmd, env=env, stdout=out, stderr=subprocess.STDOUT, cwd=tmp)
    try:
        url = f"http://127.0.0.1:{port}"
        wait_http(f"{url}/api/status?token={TOKEN}", proc, log, timeout=90)
        yield {"url": url, "root": root, "log": log}
    finally:
        stop(proc)


@pytest.fixture(scope="module")
def browser():
    """Headless Chromium (Debian's, with its chromedriver; no Selenium Manager download)."""
    webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    # --no-sandbox: we may be root; the rest: no GPU here, small /dev/shm in containers, one fixed page size
    for arg in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--window-size=1400,900",
                "--hide-scrollbars"):  # fmt: skip
        options.add_argument(arg)
    driver = webdriver.Chrome(options=options, service=Service(CHROMEDRIVER))
    driver.set_page_load_timeout(60)
    try:
        yield driver
    finally:
        driver.quit()


# ---------------------------------------------------------------------------------------------- screenshots
def difference(a: np.ndarray, b: np.ndarray) -> float:
    if a.shape != b.shape:
        return float("inf")
    return float(np.abs(a - b).mean())


def shoot(element) -> np.ndarray:
    return image(element.screenshot_as_png)


def save(driver, element, name: str):
    """``build/browser/<name>.png`` (the element) and ``<name>-page.png`` (the whole window)."""
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    (ARTIFACTS / f"{name}.png").write_bytes(element.screenshot_as_png)
    driver.save_screenshot(str(ARTIFACTS / f"{name}-page.png"))


def poll(predicate, timeout: float, interval: float = 0.5):
    """``predicate()`` until it returns something other than None or False (returned), or None after ``timeout`` s."""
    end = time.monotonic() + timeout
    while True:
        value = predicate()
        if value is not None and value is not False:
            return value
        if time.monotonic() > end:
            return None
        time.sleep(interval)


def wait_until(predicate, timeout: float, what, interval: float = 0.5):
    """:func:`poll`, failing after ``timeout`` s with ``what`` (a string, or a callable giving one then: the
    state at the failure)."""
    value = poll(predicate, timeout, interval)
    if value is None:
        pytest.fail(f"timed out after {timeout:.0f} s waiting for {what() if callable(what) else what}")
    return value


TOOLBAR = 48  # pixels: the band at the top of the notebook's 3-D view that holds pyvista's toolbar


def shoot_part(view) -> np.ndarray:
    """The 3-D view's screenshot without the notebook view's toolbar band (grey icons, not the part)."""
    a = shoot(view)
    return a[TOOLBAR:] if "cpsph-view" in (view.get_attribute("class") or "") else a


def wait_part_changed(view, before: np.ndarray, timeout: float, what, colours: bool = True) -> np.ndarray:
    """The part-only view's screenshot once the part's pixels differ from ``before`` (and it is drawn)."""

    def changed():
        a = shoot_part(view)
        return a if part_drawn(a, colours) and part_changed(a, before) else None

    return wait_until(changed, timeout, what)


def wait_changed(element, before: np.ndarray, timeout: float, what: str) -> np.ndarray:
    """A plot's screenshot once it differs from ``before``."""
    return wait_until(lambda: (lambda a: a if difference(a, before) > MIN_CHANGE else None)(shoot(element)),
                      timeout, what)  # fmt: skip


def find(driver, css: str, timeout: float = 30):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support import expected_conditions as EC
    from selenium.webdriver.support.ui import WebDriverWait

    return WebDriverWait(driver, timeout).until(EC.visibility_of_element_located((By.CSS_SELECTOR, css)))


def drag_slider(driver, css: str, dx: int):
    """Drag the handle of the ipywidgets slider ``css`` by ``dx`` pixels, as a mouse would."""
    from selenium.webdriver.common.action_chains import ActionChains

    handle = find(driver, f"{css} .noUi-handle")
    ActionChains(driver).click_and_hold(handle).move_by_offset(dx // 2, 0).move_by_offset(
        dx - dx // 2, 0
    ).release().perform()


@contextlib.contextmanager
def evidence(driver, name: str):
    """On a failure inside, keep the window as ``build/browser/<name>-failed.png`` (then re-raise)."""
    try:
        yield
    except BaseException:
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        driver.save_screenshot(str(ARTIFACTS / f"{name}-failed.png"))
        raise


def status(driver) -> str:
    return find(driver, ".cpsph-status").text


# -------------------------------------------------------------------------------------------------- tests
NOTEBOOK_CELL = """\
import cpsph
from cpsph.runner.cache import cached_run
from cpsph.viz import explore

result = cached_run(cpsph.load_case("dirichlet-constant", n=9))
explore(result)"""


def test_notebook_explore(jupyter, browser):
    """JupyterLab: run the explore cell; the view is drawn; the time slider and the plane change it; the
    probe's plot follows the probe point."""
    nbformat = pytest.importorskip("nbformat")
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    nb = nbformat.v4.new_notebook()
    nb.cells.append(nbformat.v4.new_code_cell(NOTEBOOK_CELL))
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3 (ipykernel)", "language": "python"}
    nbformat.write(nb, jupyter["root"] / "explore.ipynb")

    start_kernel(jupyter["url"], "explore.ipynb")
    d = browser
    d.set_window_size(1400, 1500)  # the whole cell output in view: element screenshots are of what shows
    with evidence(d, "explore_notebook"):
        d.get(f"{jupyter['url']}/lab/tree/explore.ipynb?token={TOKEN}&reset")
        find(d, ".jp-Notebook .jp-Cell .jp-InputArea-editor", timeout=90)
        find(d, ".jp-Notebook-ExecutionIndicator[data-status='idle']", timeout=90)  # the kernel is up
        cell = d.find_elements(By.CSS_SELECTOR, ".jp-Notebook .jp-Cell")[0]
        prompt = cell.find_element(By.CSS_SELECTOR, ".jp-InputPrompt")

        def shown():
            if "Error displaying widget" in cell.text:
                return "lost"
            views = d.find_elements(By.CSS_SELECTOR, ".cpsph-view")
            return views[0] if views and views[0].is_displayed() else None

        for attempt in range(3):
            cell.find_element(By.CSS_SELECTOR, ".jp-InputArea-editor").click()
            ActionChains(d).key_down(Keys.SHIFT).send_keys(Keys.ENTER).key_up(Keys.SHIFT).perform()
            # a Shift+Enter that reaches the page before it joins the kernel runs nothing: press it again
            if not poll(lambda: prompt.text.strip() not in ("[ ]:", ""), 15):  # [*]: running, [1]: done
                continue
            view = poll(shown, 150)  # the run (a few seconds) and the widgets' first draw
            if view is None or view == "lost":
                warnings.warn(
                    f"attempt {attempt + 1}: the explorer did not show ({view}); running the cell again", stacklevel=1
                )
                continue
            break
        else:
            pytest.fail(f"the explorer never showed; the cell reads {cell.text[-300:]!r}")
        output = find(d, ".jp-Cell-outputArea")
        wait_until(lambda: "t = 0.5" in status(d), 60, "the status line at the last output")
        save(d, output, "explore_notebook")
        part_only = find(d, ".cpsph-part-only input")
        whole = shoot_part(view)
        part_only.click()  # the part alone: the checks below look at its pixels only
        wait_until(lambda: "part only" in status(d), 30, "the status line to say part only")
        # (the frame once it has changed: the one before, with its colour bar, is not the part alone)
        first = wait_part_changed(view, whole, 60, "the part, alone, to be drawn in colour")

        drag_slider(d, ".cpsph-time", -400)  # to the first output
        wait_until(lambda: "t = 0.02" in status(d), 30, lambda: f"t = 0.02 after the drag (status: {status(d)!r})")
        after_time = wait_part_changed(view, first, 30, "the part to change with the time slider")

        before = status(d)
        drag_slider(d, ".cpsph-plane", -30)  # the plane x = 0.5 towards x = 0
        wait_until(lambda: status(d) != before, 30, "the status line to follow the plane slider")
        shown = wait_part_changed(view, after_time, 30, "the part (the clip, not only the plane) to change")
        assert "t = 0.02" in status(d)

        # each field and each boundary quantity redraws the part
        from selenium.webdriver.support.ui import Select

        # each output's own colour range: a field's pattern shows at any time (in the range fixed over every
        # output, the error at t = 0.02 is one flat colour); T itself looks the same: t = 0.02 holds its maximum
        find(d, ".cpsph-clim").find_element(By.XPATH, ".//button[normalize-space()='per time']").click()
        wait_until(lambda: "colours per time" in status(d), 30, "the status line to say colours per time")
        field = Select(find(d, ".cpsph-field select"))
        for name in ("error", "T_exact"):  # each against the one before: T_exact against T is the error alone
            field.select_by_visible_text(name)
            wait_until(lambda name=name: f"field {name}, " in status(d), 30, f"the status line to name {name}")
            shown = wait_part_changed(view, shown, 30, f"the part to change with the field {name}")
        for name in ("flux", "region", "off"):
            find(d, ".cpsph-boundary").find_element(By.XPATH, f".//button[normalize-space()='{name}']").click()
            wanted = "T_exact" if name == "off" else name  # off: the volume field chosen above
            wait_until(lambda wanted=wanted: f"field {wanted}, " in status(d), 30, f"the status line to name {wanted}")
            shown = wait_part_changed(view, shown, 30, f"the part to change with the boundary {name}",
                                      colours=name != "region")  # one region: one colour, by right  # fmt: skip

        history = find(d, ".cpsph-history")  # the probe's T(t) plot follows the probe point
        plot = shoot(history)
        probe = find(d, ".cpsph-probe-x input")
        probe.send_keys(Keys.CONTROL, "a")
        probe.send_keys("0.25", Keys.ENTER)
        plot = wait_changed(history, plot, 30, "the probe's plot to follow the probe point")

        # a right click on the part, with the plane widget over it, picks a point of the part: the plot follows
        mask = part_mask(shoot_part(view))
        rows, cols = np.nonzero(mask)
        y, x = int(np.median(rows)) + TOOLBAR, int(np.median(cols))
        assert mask[y, x], "the middle of the part's pixels is on the part"
        part_only.click()  # the widgets back: the pick goes through them
        wait_until(lambda: "part only" not in status(d), 30, lambda: f"part only off (status: {status(d)!r})")
        w, h = view.size["width"], view.size["height"]
        typed = [float(find(d, f".cpsph-probe-{c} input").get_attribute("value")) for c in "xyz"]
        ActionChains(d).move_to_element_with_offset(view, x - w // 2, y - h // 2).context_click().perform()
        wait_changed(history, plot, 30, "the probe's plot after a right click on the part")
        picked = [float(find(d, f".cpsph-probe-{c} input").get_attribute("value")) for c in "xyz"]
        assert picked != typed and all(-1e-6 <= v <= 1 + 1e-6 for v in picked), picked  # in the unit cube
        save(d, output, "explore_notebook-probe")

        # the part turns: a drag that starts in the view's corner, off the part and its plane, rotates the camera
        # (the status line, which names the plane, stays as it was: the drag did not move the plane)
        whole = shoot_part(view)
        part_only.click()
        wait_until(lambda: "part only" in status(d), 30, "the status line to say part only again")
        turned_from = wait_part_changed(view, whole, 30, "the part alone again")
        before = status(d)
        ActionChains(d).move_to_element_with_offset(view, -w // 2 + 12, h // 2 - 12).click_and_hold().move_by_offset(
            60, -20
        ).move_by_offset(60, -20).release().perform()
        wait_part_changed(view, turned_from, 30, "the part to turn with a drag")
        save(d, output, "explore_notebook-turned")
        assert status(d) == before


def red_pixels(a: np.ndarray) -> int:
    """Pixels of pure-ish red (matplotlib's "red": the chart's star for this run)."""
    r, g, b = a[..., 0], a[..., 1], a[..., 2]
    return int(((r > 200) & (g < 80) & (b < 80)).sum())


@pytest.fixture
def app(tmp_path):
    """``cpsph explore dirichlet-constant --port P`` (a private run cache): its URL; stopped at the end."""
    pytest.importorskip("trame")
    port, log = free_port(), tmp_path / "explore.log"
    cmd = [sys.executable, "-m", "cpsph", "explore", "dirichlet-constant", "--port", str(port)]
    with open(log, "w") as out:
        proc = subprocess.Popen(cmd, env=server_env(tmp_path), stdout=out, stderr=subprocess.STDOUT, cwd=tmp_path)
    try:
        # the URL it prints carries the token that its page needs (without it: 403)
        printed = wait_until(lambda: re.search(r"http://127\.0\.0\.1:\d+/\?token=\S+", log_tail(log, 100_000))
                             if proc.poll() is None else pytest.fail(f"cpsph explore exited:\n{log_tail(log)}"),
                             90, "cpsph explore's URL")  # fmt: skip
        yield printed.group(0)
    finally:
        stop(proc)


def test_case_explorer_runs_a_case(app, browser):
    """The case explorer: set n, click Run; the run's view is drawn and its point (a red star) is on the chart."""
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    d = browser
    d.set_window_size(1400, 900)
    with evidence(d, "explore_app"):
        d.get(app)
        n = find(d, "#cpsph-n", timeout=60)  # vuetify puts the id on the <input>
        n.send_keys(Keys.CONTROL, "a")
        n.send_keys("9", Keys.TAB)
        chart = find(d, "#cpsph-chart")
        before = shoot(chart)
        find(d, "#cpsph-run").click()
        wait_until(lambda: find(d, "#cpsph-status").text.startswith("done"), 120,
                   lambda: f"the run to finish (status: {find(d, '#cpsph-status').text!r})")  # fmt: skip
        view = find(d, "#cpsph-view")
        after = wait_until(lambda: (lambda a: a if red_pixels(a) > 30 else None)(shoot(chart)), 30,
                           "the run's red star on the speed-accuracy chart")  # fmt: skip
        assert red_pixels(before) < red_pixels(after) and difference(before, after) > MIN_CHANGE
        assert "n = 9" in find(d, "#cpsph-status").text
        save(d, find(d, "body"), "explore_app")

        # the view's own controls: the part alone, then the field and the time each redraw it
        # vuetify puts the ids on <input>s that it hides under its own controls: click those
        whole = shoot_part(view)
        d.find_element(By.XPATH, "//label[normalize-space()='part only']").click()
        shown = wait_part_changed(view, whole, 60, "the run's part, alone, drawn in colour")
        d.find_element(By.ID, "cpsph-field").find_element(By.XPATH, "ancestor::div[contains(@class,'v-field')][1]").click()
        find(d, ".v-overlay .v-list-item[role='option']", timeout=10)
        d.find_element(By.XPATH, "//div[contains(@class,'v-list-item') and normalize-space()='error']").click()
        # (one flat colour may be right here: the error at the last output in the range of every output)
        shown = wait_part_changed(view, shown, 30, "the part to change with the field (error)", colours=False)
        slider = find(d, ".v-slider-thumb")
        slider.send_keys(Keys.HOME)  # the first output
        wait_until(lambda: "t = 0.02" in d.find_element(By.CSS_SELECTOR, ".v-slider").text, 30,
                   lambda: f"the time label at t = 0.02 ({d.find_element(By.CSS_SELECTOR, '.v-slider').text!r})")  # fmt: skip
        wait_part_changed(view, shown, 30, "the part to change with the time", colours=False)
        save(d, find(d, "body"), "explore_app-controls")
