"""Run every notebook at full size through a Jupyter kernel and write NAME.ipynb
with its outputs (the committed, rendered versions). From the repository root:

    python notebooks/_execute.py [NAME ...]

Files the notebooks write (the quick start's GIF) go to a temporary folder."""

import sys
import tempfile
import time
from pathlib import Path

import jupytext
from nbclient import NotebookClient

HERE = Path(__file__).resolve().parent


def main(names):
    names = names or sorted(p.stem for p in HERE.glob("0*.py"))
    with tempfile.TemporaryDirectory() as work:
        for name in names:
            t = time.perf_counter()
            nb = jupytext.read(HERE / f"{name}.py")
            nb.metadata["kernelspec"] = {
                "name": "python3",
                "display_name": "Python 3",
                "language": "python",
            }
            NotebookClient(
                nb,
                timeout=3600,
                kernel_name="python3",
                resources={"metadata": {"path": work}},
            ).execute()
            jupytext.write(nb, HERE / f"{name}.ipynb", fmt="ipynb")
            print(f"{name}: {time.perf_counter() - t:.0f} s", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
