"""Check a built documentation site for what `mkdocs build --strict` cannot see.

Run: `python docs/scripts/check_site.py SITE_DIR` after
`mkdocs build --strict --site-dir SITE_DIR`. Exits 1 and names every failed check:

- the model page carries arithmatex math and loads MathJax (or KaTeX);
- the find_gait API page shows typed signatures, with the result type a link;
- the model page shows the walker diagram;
- notebook 01's film is an <img>, not the text of an IPython display object;
- the Getting started and FAQ pages exist.

Only the standard library: the checks are string tests on the HTML, and the
functions take the HTML text, so tests/test_docs.py runs them on hand-made samples.
"""

import re
import sys
from pathlib import Path

#: page -> its HTML file in the built site (mkdocs' directory URLs).
PAGES = {
    "model": "model/index.html",
    "api": "api/gaits/index.html",
    "notebook": "notebooks/01_quickstart/index.html",
    "getting_started": "getting-started/index.html",
    "faq": "faq/index.html",
}


def math_problems(html: str) -> list[str]:
    """What the model page lacks for rendered math: arithmatex markup (block and
    inline) and a MathJax or KaTeX script."""
    problems = []
    if not re.search(r'<div class="arithmatex">\s*\\\[', html):
        problems.append("model page: no display math (arithmatex block, \\[ ... \\])")
    if not re.search(r'<span class="arithmatex">\\\(', html):
        problems.append("model page: no inline math (arithmatex span, \\( ... \\))")
    if not re.search(r'<script[^>]+src="[^"]*(mathjax|katex)[^"]*"', html, re.I):
        problems.append("model page: no MathJax or KaTeX script tag")
    return problems


def annotation_problems(html: str) -> list[str]:
    """What the find_gait API page lacks: its signature, parameter annotations, and
    a cross-reference link to the `Gait` it returns."""
    problems = []
    start = html.find('id="jaxwalk.find_gait"')
    if start < 0:
        return ["API page: no find_gait entry"]
    # The entry runs to the next documented object's heading.
    end = html.find('class="doc doc-heading"', start + 30)
    entry = html[start : end if end > 0 else None]
    text = re.sub(r"<[^>]+>", "", entry)
    if not re.search(r"model\s*:\s*AbstractWalker", text):
        problems.append("API page: find_gait's signature shows no parameter annotation")
    if not re.search(r"-&gt;\s*Gait|->\s*Gait", text):
        problems.append("API page: find_gait's signature shows no return annotation")
    if not re.search(r'<a [^>]*href="[^"]*#jaxwalk\.Gait"', entry):
        problems.append("API page: find_gait has no cross-reference link to Gait")
    return problems


def diagram_problems(html: str) -> list[str]:
    """Whether the model page shows the walker diagram."""
    if re.search(r'<img [^>]*src="[^"]*walker_diagram\.png"', html):
        return []
    return ["model page: the walker diagram (walker_diagram.png) is not shown"]


def gif_problems(html: str) -> list[str]:
    """Whether notebook 01's film is an image rather than a display object's text."""
    problems = []
    if "IPython.core.display.Image object" in html:
        problems.append(
            "notebook 01: the GIF shows as <IPython.core.display.Image object>"
        )
    if not re.search(r'<img [^>]*src="(data:image/gif|[^"]*\.gif")', html):
        problems.append("notebook 01: no <img> of the GIF")
    return problems


def download_problems(html: str) -> list[str]:
    """Whether a notebook page links its .ipynb for download."""
    if re.search(r'<a [^>]*href="[^"]*\.ipynb"', html):
        return []
    return ["notebook 01: no download link to the .ipynb"]


def check(site: Path) -> list[str]:
    """Every problem of the built site at `site`, as sentences (empty: all good)."""
    html = {}
    problems = []
    for name, rel in PAGES.items():
        path = site / rel
        if path.is_file():
            html[name] = path.read_text(encoding="utf-8")
        else:
            problems.append(f"missing page: {rel}")
    if "model" in html:
        problems += math_problems(html["model"]) + diagram_problems(html["model"])
    if "api" in html:
        problems += annotation_problems(html["api"])
    if "notebook" in html:
        problems += gif_problems(html["notebook"]) + download_problems(html["notebook"])
    return problems


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print("usage: python docs/scripts/check_site.py SITE_DIR", file=sys.stderr)
        return 2
    problems = check(Path(argv[1]))
    for p in problems:
        print(f"check_site: {p}", file=sys.stderr)
    if not problems:
        print(f"check_site: {argv[1]}: math, annotations, diagram, GIF, pages: ok")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
