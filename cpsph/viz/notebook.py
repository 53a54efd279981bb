"""Execute the case notebooks (jupytext ``# %%`` scripts or ``.ipynb``) headlessly with nbclient.

``python -m cpsph.viz.notebook notebooks/01_dirichlet_constant.py ... [--size quick] [--out build/notebooks]``
runs each in a fresh ``python3`` kernel with the notebook's folder as working directory and
``CPSPH_SIZE`` set, and writes the executed ``.ipynb`` (with its outputs) under ``--out``. The kernel
inherits the environment, so ``CPSPH_GALLERY`` and ``CPSPH_CACHE`` reach the notebook.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path


def read(path):
    """The notebook at ``path`` (``.py`` percent script through jupytext, or ``.ipynb``)."""
    import jupytext

    return jupytext.read(str(path))


def execute(path, *, size: str | None = None, timeout: int = 1200, env: dict | None = None, headless: bool = True):
    """Execute the notebook at ``path``; returns the executed notebook (nbformat). Raises on a failing cell."""
    from nbclient import NotebookClient

    path = Path(path)
    nb = read(path)
    saved = dict(os.environ)
    os.environ.update({"CPSPH_HEADLESS": "1" if headless else "0", **(env or {})})  # headless: static views
    if size:
        os.environ["CPSPH_SIZE"] = size
    try:
        NotebookClient(
            nb, kernel_name="python3", timeout=timeout, resources={"metadata": {"path": str(path.parent.resolve())}}
        ).execute()
    finally:
        os.environ.clear()
        os.environ.update(saved)
    return nb


def main(argv=None) -> int:
    import nbformat

    p = argparse.ArgumentParser(prog="python -m cpsph.viz.notebook", description=__doc__.splitlines()[0])
    p.add_argument("notebooks", nargs="+")
    p.add_argument("--size", choices=("tiny", "quick", "paper"))
    p.add_argument("--out", help="write the executed notebooks here (.ipynb)")
    p.add_argument("--timeout", type=int, default=300, help="seconds per cell (raise it for SIZE=paper)")
    p.add_argument("--retries", type=int, default=1, help="reruns of a notebook whose cell timed out")
    args = p.parse_args(argv)
    from nbclient.exceptions import CellTimeoutError, DeadKernelError

    for name in args.notebooks:
        start = time.perf_counter()
        for attempt in range(args.retries + 1):
            try:
                nb = execute(name, size=args.size, timeout=args.timeout)
                break
            except (CellTimeoutError, DeadKernelError) as exc:
                # seen under heavy load: a kernel reply lost, both sides idle; the rerun reads the cached runs
                if attempt == args.retries:
                    raise
                print(f"{name}: {type(exc).__name__}, running it again", flush=True)
        print(f"{name}: executed in {time.perf_counter() - start:.1f} s", flush=True)
        if args.out:
            out = Path(args.out)
            out.mkdir(parents=True, exist_ok=True)
            nbformat.write(nb, out / (Path(name).stem + ".ipynb"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
