"""``make lab``: JupyterLab on the notebooks, leaving the repository's tracked files as they were.

``python -m cpsph.viz.lab [--port P] [--root DIR] [JUPYTER OPTIONS]`` (what ``make lab`` runs) starts
JupyterLab on 127.0.0.1 with no browser (it prints a URL with its token) and two settings that keep a user's
exploring out of ``git status``:

- **figures**: the kernel runs without ``CPSPH_GALLERY``, so the notebooks draw into the per-user folder
  of :func:`cpsph.viz.gallery.gallery_dir` (``~/.cache/cpsph/figures``), never into ``gallery/``, which only
  ``make gallery`` writes;
- **outputs**: a pre-save hook (:func:`pre_save`) writes a tracked notebook (``.ipynb`` that git knows) as
  the repository holds it: no outputs, no execution counts, no widget state, the notebook's metadata as
  on disk. The outputs stay in the open page; jupytext writes the paired ``# %%`` script from the same
  notebook, which holds no outputs anyway. A notebook git does not track (a copy saved elsewhere, a new
  one) is saved as it is, outputs and all;
- **checkpoints**: Jupyter's checkpoints go to ``lab-checkpoints/`` beside that figures folder, not to
  ``.ipynb_checkpoints/`` in the repository.

The hook edits only what it is given to save; an error in it is logged by Jupyter and the save goes on
(Jupyter's rule for hooks), so a user's edits are never lost to it.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

HOST = "127.0.0.1"
DEFAULT_PORT = 8888
# cell metadata that records the page's state, not the notebook: never saved into a tracked notebook
VOLATILE_CELL_METADATA = ("execution", "scrolled", "collapsed", "jupyter", "ExecuteTime", "trusted")


def tracked(path: Path) -> bool:
    """Whether git tracks ``path`` (without git, or outside a repository: a notebook with its paired
    ``.py`` beside it, as a source tree ships them)."""
    try:
        proc = subprocess.run(["git", "-C", str(path.parent), "ls-files", "--error-unmatch", path.name],
                              capture_output=True, timeout=10)  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return path.with_suffix(".py").exists()
    if proc.returncode == 0:
        return True
    inside = subprocess.run(["git", "-C", str(path.parent), "rev-parse", "--is-inside-work-tree"],
                            capture_output=True, timeout=10)  # fmt: skip
    return inside.returncode != 0 and path.with_suffix(".py").exists()


def clean(nb: dict, metadata: dict | None = None) -> dict:
    """``nb`` (a notebook as a dict, edited in place and returned) as the repository keeps it: code cells
    without outputs or execution counts, no volatile cell metadata, and ``metadata`` (the file's own, when
    given) as the notebook's."""
    for cell in nb.get("cells", []):
        if cell.get("cell_type") == "code":
            cell["outputs"] = []
            cell["execution_count"] = None
        for key in VOLATILE_CELL_METADATA:
            cell.get("metadata", {}).pop(key, None)
    if metadata is not None:
        nb["metadata"] = metadata
    else:
        for key in ("widgets", "language_info"):
            nb.get("metadata", {}).pop(key, None)
    return nb


def pre_save(model, path, contents_manager, **_):
    """Jupyter's pre-save hook: a tracked notebook is saved as :func:`clean` makes it (its metadata kept
    as on disk), anything else untouched."""
    if model.get("type") != "notebook" or not str(path).endswith(".ipynb"):
        return
    os_path = Path(contents_manager._get_os_path(path))
    if not os_path.exists() or not tracked(os_path):
        return
    try:
        on_disk = json.loads(os_path.read_text(encoding="utf-8")).get("metadata")
    except (OSError, ValueError):
        on_disk = None
    clean(model["content"], on_disk)


def environment(base=None) -> dict:
    """The lab's environment: ``base`` (default this process's) with the live views on
    (``CPSPH_HEADLESS=0``) and without ``CPSPH_GALLERY`` (figures to the per-user folder)."""
    out = dict(os.environ if base is None else base)
    out["CPSPH_HEADLESS"] = "0"
    out.pop("CPSPH_GALLERY", None)
    return out


def arguments(port: int = DEFAULT_PORT, root=None, extra=()) -> list[str]:
    """JupyterLab's command-line options for the lab on ``root`` (default ``notebooks/`` beside this
    package's repository, else the working directory)."""
    if root is None:
        here = Path(__file__).resolve().parents[2] / "notebooks"
        root = here if here.is_dir() else Path.cwd()
    from .gallery import figures_dir

    checkpoints = figures_dir().parent / "lab-checkpoints"  # not .ipynb_checkpoints/ in the repository
    args = [f"--ip={HOST}", f"--port={port}", "--no-browser", f"--ServerApp.root_dir={Path(root).resolve()}",
            "--ContentsManager.pre_save_hook=cpsph.viz.lab.pre_save", f"--FileCheckpoints.checkpoint_dir={checkpoints}"]  # fmt: skip
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        args.append("--allow-root")  # a container's root: JupyterLab refuses it otherwise
    return [*args, *extra]


def main(argv=None) -> int:
    import argparse

    p = argparse.ArgumentParser(prog="python -m cpsph.viz.lab", description=__doc__.splitlines()[0])
    p.add_argument("--port", type=int, default=DEFAULT_PORT)
    p.add_argument("--root", help="the folder the lab opens (default notebooks/)")
    args, extra = p.parse_known_args(argv)
    command = [sys.executable, "-m", "jupyterlab", *arguments(args.port, args.root, extra)]
    os.execve(sys.executable, command, environment())  # JupyterLab in this process: Ctrl-C and signals reach it
    return 0  # not reached


if __name__ == "__main__":
    sys.exit(main())
