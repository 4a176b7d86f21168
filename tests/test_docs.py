"""The built-site checker (docs/scripts/check_site.py) on hand-made HTML: it passes a
page that has what the site needs and names what a page lacks. No mkdocs needed."""

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location(
    "check_site", ROOT / "docs" / "scripts" / "check_site.py"
)
check_site = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(check_site)

MODEL = r"""<html><body>
<img alt="walker" src="../images/walker_diagram.png" />
<p>Gravity is <span class="arithmatex">\(g\,(\sin\gamma, -\cos\gamma)\)</span>.</p>
<div class="arithmatex">\[ M(q)\,\ddot q + C(q, \dot q) + G(q) = 0 \]</div>
<script src="../javascripts/mathjax.js"></script>
<script src="https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js"></script>
</body></html>"""

API = """<h2 id="jaxwalk.find_gait" class="doc doc-heading">find_gait</h2>
<div class="doc-signature"><code>find_gait(model: <a class="autorefs" href="../walkers/#jaxwalk.AbstractWalker">AbstractWalker</a>,
guess=None) -&gt; <a class="autorefs" href="#jaxwalk.Gait">Gait</a></code></div>
<p><strong>Returns:</strong> a <a href="#jaxwalk.Gait"><code>Gait</code></a>.</p>
<h2 id="jaxwalk.Gait" class="doc doc-heading">Gait</h2>"""

NOTEBOOK = """<div class="jp-RenderedHTMLCommon"><img src="data:image/gif;base64,R0lGODlh"
alt="The walk as a film"></div><a href="01_quickstart.ipynb" download>Download</a>"""


@pytest.fixture
def site(tmp_path):
    """A tiny built site with every page the checker reads."""
    pages = {
        "model": MODEL,
        "api": API,
        "notebook": NOTEBOOK,
        "getting_started": "<h1>Getting started</h1>",
        "faq": "<h1>FAQ</h1>",
    }
    for name, rel in check_site.PAGES.items():
        path = tmp_path / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(pages[name], encoding="utf-8")
    return tmp_path


def test_a_complete_site_passes(site, capsys):
    assert check_site.check(site) == []
    assert check_site.main(["check_site.py", str(site)]) == 0
    assert "ok" in capsys.readouterr().out


def test_math_needs_markup_and_a_script():
    assert check_site.math_problems(MODEL) == []
    # Equations as inline code, as the page had them, and no MathJax.
    plain = "<p><code>M q̈ = f</code></p>"
    problems = check_site.math_problems(plain)
    assert len(problems) == 3
    no_script = MODEL.replace("mathjax", "other")
    assert check_site.math_problems(no_script) == [
        "model page: no MathJax or KaTeX script tag"
    ]
    katex = no_script.replace(
        "</body>", '<script src="https://cdn.example/katex.min.js"></script></body>'
    )
    assert check_site.math_problems(katex) == []


def test_annotations_need_types_and_a_gait_link():
    assert check_site.annotation_problems(API) == []
    untyped = """<h2 id="jaxwalk.find_gait" class="doc doc-heading">find_gait</h2>
<code>find_gait(model, guess=None)</code><p>Returns: a Gait.</p>"""
    assert len(check_site.annotation_problems(untyped)) == 3
    assert check_site.annotation_problems("<p>nothing</p>") == [
        "API page: no find_gait entry"
    ]


def test_the_gif_must_be_an_image():
    assert check_site.gif_problems(NOTEBOOK) == []
    as_text = "<pre>&lt;IPython.core.display.Image object&gt;</pre>"
    assert len(check_site.gif_problems(as_text)) == 2
    assert check_site.gif_problems('<img src="out/quickstart_walk.gif">') == []
    assert check_site.download_problems(NOTEBOOK) == []
    assert check_site.download_problems("<p>no link</p>") != []


def test_missing_pages_and_diagram_are_named(site, capsys):
    (site / "faq" / "index.html").unlink()
    (site / "model" / "index.html").write_text(MODEL.replace("walker_diagram", "x"))
    problems = check_site.check(site)
    assert "missing page: faq/index.html" in problems
    assert any("walker diagram" in p for p in problems)
    assert check_site.main(["check_site.py", str(site)]) == 1
    assert "check_site: missing page" in capsys.readouterr().err
