"""The layering of docs/architecture.md, checked on the source: a module imports only
from its own layer or below, and never another module's underscore names."""

import ast
import subprocess
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "jaxwalk"

#: docs/architecture.md's layers, bottom (0) to top. Infrastructure and the result
#: codes are at the bottom: every layer may use them. The package's face (`""`)
#: sits below the applications: `jw.reproduce` is a lazy attribute, so importing
#: jaxwalk imports none of them.
LAYERS = {
    0: (
        "_results",
        "_misc",
        "_config",
        "_batch",
        "_cache",
        "_version",
        "_strategies",
        "_outputs",
        "_distributions",
    ),
    1: ("_models",),
    2: ("_presets", "_mechanics", "_newton", "_event", "_integrator"),
    3: ("_hybrid",),
    4: ("_arguments", "_stride"),
    5: ("_walk", "_simulate"),
    6: ("_gait",),
    7: ("_find",),
    8: ("_sensitivity",),
    9: (
        "_sweep",
        "_axes",
        "_kinds",
        "_arclength",
        "_continuation",
        "_boundary",
        "_atlas",
        "_design",
        "_basin",
        "_bifurcation",
        "_distributed",
        "_gsa",
    ),
    10: ("_io", "_animation", "plot", "axes", "presets", ""),
    11: ("_apps", "__main__"),
}
RANK = {name: rank for rank, names in LAYERS.items() for name in names}


def _top(module):
    """`"_sweep"` for `jaxwalk._sweep._table`, `""` for the package itself."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _imports():
    """`(importer, imported module, name)` for every relative import in jaxwalk."""
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        if is_package:
            parts = parts[:-1]
        module = ".".join(parts)
        here = parts if is_package else parts[:-1]
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level:
                base = here[: len(here) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
                out += [(module, target, a.name) for a in node.names]
    return out


IMPORTS = _imports()


def test_every_module_has_a_layer():
    tops = {_top(m) for m, _, _ in IMPORTS} | {_top(t) for _, t, _ in IMPORTS}
    assert tops <= set(RANK), (
        f"not in docs/architecture.md's layers: {tops - set(RANK)}"
    )
    assert len(IMPORTS) > 100  # the parser sees the package's imports


def test_imports_go_down():
    up = [
        f"{importer} imports {target}.{name}"
        for importer, target, name in IMPORTS
        if _top(importer) != _top(target) and RANK[_top(importer)] < RANK[_top(target)]
    ]
    assert not up, up


def test_importing_jaxwalk_imports_no_application():
    # The face reaches `reproduce` only on first use (a module `__getattr__`).
    code = (
        "import sys, jaxwalk as jw; "
        "assert not [m for m in sys.modules if m.startswith('jaxwalk._apps')]; "
        "assert 'reproduce' in dir(jw); "
        "from jaxwalk._apps._reproduce import reproduce; "
        "assert jw.reproduce is reproduce"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]


def test_no_underscore_names_across_modules():
    bad = []
    for importer, target, name in IMPORTS:
        if not name.startswith("_") or name == "__version__":
            continue
        submodule = PACKAGE.parent.joinpath(*f"{target}.{name}".split("."))
        if not (submodule.with_suffix(".py").is_file() or submodule.is_dir()):
            bad.append(f"{importer}: from {target} import {name}")
    assert not bad, bad
