"""`make lab` leaves the repository clean: a tracked notebook saved from the lab holds no outputs, and the
notebooks draw their figures into a per-user folder, not ``gallery/``.

The lab is started as ``make lab`` starts it (``python -m cpsph.viz.lab``) on a copy of a notebook in a
temporary git repository, and saved through its contents API, as the page's Save does (a PUT of the
notebook's model). The slow test first executes notebook 01 at the tiny size in the lab's environment.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

pytest.importorskip("jupyterlab")
pytest.importorskip("jupytext")
if shutil.which("git") is None:
    pytest.skip("git is needed to see what changed", allow_module_level=True)

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
NAME = "01_dirichlet_constant"
TOKEN = "cpsph-lab-test"


def git(repo, *args) -> str:
    return subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True, check=True).stdout


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def repo(tmp_path):
    """A git repository holding notebook 01 (its .py and .ipynb, as tracked here), committed."""
    root = tmp_path / "repo"
    (root / "notebooks").mkdir(parents=True)
    for suffix in (".py", ".ipynb"):
        shutil.copy(NOTEBOOKS / f"{NAME}{suffix}", root / "notebooks" / f"{NAME}{suffix}")
    git(root, "init", "-q")
    git(root, "add", ".")
    git(root, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "notebooks")
    return root


@pytest.fixture
def lab(repo, tmp_path):
    """``python -m cpsph.viz.lab`` on ``repo/notebooks`` (a fixed token, private Jupyter and cache folders)."""
    port = free_port()
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path / "xdg"), "JUPYTER_RUNTIME_DIR": str(tmp_path / "runtime"), "JUPYTER_DATA_DIR": str(tmp_path / "data"),
           "JUPYTERLAB_SETTINGS_DIR": str(tmp_path / "settings"), "JUPYTERLAB_WORKSPACES_DIR": str(tmp_path / "ws")}  # fmt: skip
    log = tmp_path / "lab.log"
    cmd = [sys.executable, "-m", "cpsph.viz.lab", f"--port={port}", f"--root={repo / 'notebooks'}",
           f"--IdentityProvider.token={TOKEN}", "--ServerApp.port_retries=0", "--LabApp.news_url=",
           "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate"]  # fmt: skip
    with open(log, "w") as out:
        proc = subprocess.Popen(cmd, env=env, stdout=out, stderr=subprocess.STDOUT, cwd=tmp_path)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 90
        while True:
            if proc.poll() is not None or time.monotonic() > deadline:
                pytest.fail(f"the lab did not start:\n{log.read_text()[-3000:]}")
            try:
                with urllib.request.urlopen(f"{url}/api/status?token={TOKEN}", timeout=2):
                    break
            except OSError:
                time.sleep(0.25)
        yield url
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()


def contents(url, path, model=None) -> dict:
    """GET (or, with ``model``, PUT: the page's Save) ``/api/contents/path``."""
    data = None if model is None else json.dumps(model).encode()
    req = urllib.request.Request(f"{url}/api/contents/{path}?token={TOKEN}", data=data,
                                 method="GET" if model is None else "PUT",
                                 headers={"Content-Type": "application/json"})  # fmt: skip
    with urllib.request.urlopen(req, timeout=60) as r:
        return json.loads(r.read())


def as_run_in_the_page(nb: dict) -> dict:
    """What a run in the lab adds to a notebook: outputs, counts, widget state, the kernel's language."""
    for i, cell in enumerate(c for c in nb["cells"] if c["cell_type"] == "code"):
        cell["outputs"] = [{"output_type": "stream", "name": "stdout", "text": f"cell {i} ran\n"}]
        cell["execution_count"] = i + 1
        cell["metadata"]["execution"] = {"iopub.status.busy": "2026-01-01T00:00:00Z"}
    nb["metadata"]["language_info"] = {"name": "python", "version": sys.version.split()[0]}
    nb["metadata"]["widgets"] = {"application/vnd.jupyter.widget-state+json": {"state": {}, "version_major": 2,
                                                                               "version_minor": 0}}  # fmt: skip
    return nb


def test_saving_a_tracked_notebook_leaves_git_clean(repo, lab):
    path = f"{NAME}.ipynb"
    model = contents(lab, path)
    before = (repo / "notebooks" / path).stat().st_mtime_ns
    contents(lab, path, {"type": "notebook", "format": "json", "content": as_run_in_the_page(model["content"])})
    assert (repo / "notebooks" / path).stat().st_mtime_ns != before  # it was written, and ...
    assert git(repo, "status", "--porcelain") == ""  # ... both paired files are as committed
    # a notebook git does not track keeps what it is saved with
    copy = as_run_in_the_page(contents(lab, path)["content"])
    contents(lab, "scratch.ipynb", {"type": "notebook", "format": "json", "content": copy})
    saved = json.loads((repo / "notebooks" / "scratch.ipynb").read_text())
    assert any(c.get("outputs") for c in saved["cells"]) and "widgets" in saved["metadata"]


def test_figures_go_to_the_user_folder_unless_make_gallery(monkeypatch, tmp_path):
    from cpsph.viz import gallery, lab

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.delenv("CPSPH_GALLERY", raising=False)
    assert gallery.gallery_dir() == tmp_path / "xdg" / "cpsph" / "figures"
    monkeypatch.setenv("CPSPH_GALLERY", str(tmp_path / "g"))
    assert gallery.gallery_dir() == tmp_path / "g"
    env = lab.environment()  # the lab's kernel runs without it, with the live views on
    assert "CPSPH_GALLERY" not in env and env["CPSPH_HEADLESS"] == "0"


@pytest.mark.slow
def test_notebook_run_as_in_the_lab_leaves_git_clean(repo, lab, tmp_path):
    """Notebook 01 executed at the tiny size in the lab's environment (its folder, no CPSPH_GALLERY, live
    views), then saved through the lab: git status is clean and the figures are in the user's folder."""
    from nbclient import NotebookClient

    from cpsph.viz.lab import environment

    path = f"{NAME}.ipynb"
    nb = __import__("nbformat").from_dict(contents(lab, path)["content"])
    env = environment({**os.environ, "CPSPH_SIZE": "tiny", "CPSPH_CACHE": str(tmp_path / "cache"),
                       "XDG_CACHE_HOME": str(tmp_path / "xdg"), "MPLBACKEND": "Agg"})  # fmt: skip
    saved = dict(os.environ)
    os.environ.clear()
    os.environ.update(env)
    try:
        NotebookClient(nb, kernel_name="python3", timeout=300,
                       resources={"metadata": {"path": str(repo / "notebooks")}}).execute()  # fmt: skip
    finally:
        os.environ.clear()
        os.environ.update(saved)
    assert any(c.get("outputs") for c in nb.cells if c.cell_type == "code")
    contents(lab, path, {"type": "notebook", "format": "json", "content": nb})
    assert git(repo, "status", "--porcelain") == ""
    figures = tmp_path / "xdg" / "cpsph" / "figures"
    assert (figures / "fig01.png").stat().st_size > 1000 and (figures / "table1.md").exists()
    assert not (repo / "gallery").exists()
