"""Sphinx configuration of the safewing documentation.

Build: ``bash .ci/docs`` (or ``python -m sphinx -W --keep-going -b html docs docs/_build/html``).
Every ``docs/*.md`` page is picked up by the toctree glob of ``index.md``; every
``examples/gallery/plot_*.py`` is executed by sphinx-gallery at build time, so an example that
stops working breaks the build.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
# Build against the source tree (a checkout need not be installed to build its docs).
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(HERE / "_ext"))  # safewing_docs: the scenario-key reference, offline MathJax
# Figures without a display; the gallery's examples use matplotlib's object-oriented API.
os.environ.setdefault("MPLBACKEND", "Agg")

import safewing  # noqa: E402

project = "safewing"
author = "the safewing authors"
copyright = "the safewing authors, BSD-3-Clause"
release = safewing.__version__
version = ".".join(release.split(".")[:2])

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
    "sphinxarg.ext",  # the command-line reference (cli.md), generated from the parser
    "safewing_docs",
]

# --- maths offline: MathJax 3 from the docs extra, copied by safewing_docs ------------------
mathjax_path = "mathjax/tex-chtml.js"  # relative to _static: no CDN

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "generated/*.md", "auto_examples/*.ipynb", "auto_examples/*.py", "**/*.zip"]
templates_path = ["_templates"]

# --- warnings: every unresolved reference is an error under -W ------------------------------
nitpicky = True
# The only references left unresolved on purpose. Intersphinx would resolve the external ones,
# but it downloads inventories at build time and the CI machine has no network beyond package
# registries, so external types are named here instead (each a real type, spelled as in the
# docstrings), plus the words numpydoc's type parser turns into references.
nitpick_ignore_regex = [
    # private base classes (``_Named`` of the status enums) and type variables (``T``) are not
    # part of the API.
    ("py:class", r"safewing(\.\w+)*\._\w+"),
    ("py:obj", r"safewing(\.\w+)*\.[A-Z]"),
    # numpy, scipy and matplotlib types in signatures and docstrings (external: no intersphinx).
    (
        "py:(class|obj)",
        r"(numpy\.)?(typing\.)?(ndarray|NDArray|ArrayLike|dtype|generic|floating|integer|bool_?)(\[.*\])?",
    ),
    ("py:(class|obj)", r"np\..*|numpy\..*|scipy\..*|matplotlib\..*|Axes|Figure|Generator"),
    # Python standard-library types that are not builtins (external: no intersphinx).
    (
        "py:(class|obj)",
        r"(pathlib\.)?Path|os\.PathLike|PathLike|(collections\.abc\.|typing\.)?"
        r"(Callable|Iterable|Iterator|Sequence|Mapping|MutableMapping|Hashable)(\[.*\])?",
    ),
    (
        "py:(class|obj|mod)",
        r"abc\.ABC|tomllib|concurrent\.futures\..*|Executor|enum\..*|IntEnum|argparse\..*|sqlite3\..*",
    ),
    # the frameworks the applications plug into (optional extras; no intersphinx)
    ("py:(class|obj)", r"(gymnasium|pettingzoo|bluesky)\..*"),
    # shape letters numpydoc's type parser reads as names ("ndarray (C, 2)", "(K_i, 3)").
    ("py:obj", r"[A-Z](_\w+)?"),
]

# --- autodoc / autosummary / numpydoc -------------------------------------------------------
autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {"members": True, "inherited-members": False, "show-inheritance": False}
autodoc_typehints = "none"  # types are written in the numpydoc sections, with shapes and units
autodoc_member_order = "bysource"
add_module_names = False
numpydoc_show_class_members = False  # the class template lists the members itself
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = True
# Words in numpydoc type lines that describe a shape, a unit or an option rather than a type.
numpydoc_xref_ignore = {
    "of",
    "or",
    "optional",
    "default",
    "shape",
    "each",
    "int8",
    "int64",
    "float64",
    "bool",
    "int16",
    "int32",
    "N",
    "P",
    "R",
    "T",
    "K",
    "M",
    "m",
    "s",
    "rad",
    "the",
    "one",
    "a",
    "an",
    "per",
    "to",
    # argument names in "callable (t, states, goals) -> u_hat"-style type lines
    "x1",
    "x2",
    "u1",
    "u2",
    "t",
    "states",
    "goals",
    "u_hat",
    "steps",
    "length",
    "result",
    "index",
    "path",
    "folder",
    # words of the type lines of the application modules (campaign, envs, engine, replay)
    "value",
    "values",
    "done",
    "total",
    "failed",
    "world",
    "with",
    "unordered",
    "u",
    "status",
    "scenario",
    "rows",
    "rows_a",
    "rows_b",
    "qp_a",
    "pair",
    "pairs",
    "name",
    "listed",
    "inside",
    "in",
    "h",
    "gain",
    "first",
    "every",
    "distance",
    "degree",
    "beta",
    "are",
    "xi",
    "float32",
    "k",
    "b",
    "active",
    "own_substeps",
}
# numpydoc's default aliases point builtins at intersphinx targets (``python:float``); without
# intersphinx they are plain names, which Sphinx resolves as builtins.
numpydoc_xref_aliases = {
    name: name for name in ("float", "int", "str", "dict", "list", "tuple", "bool", "bytes", "object", "type")
} | {
    "None": "None",
    "True": "True",
    "False": "False",
    "callable": "collections.abc.Callable",
    "sequence": "collections.abc.Sequence",
    "iterable": "collections.abc.Iterable",
    "array_like": "numpy.typing.ArrayLike",
    "array-like": "numpy.typing.ArrayLike",
    "ndarray": "numpy.ndarray",
    "array": "numpy.ndarray",
    "Path": "pathlib.Path",
    "mapping": "collections.abc.Mapping",
}
numpydoc_validation_checks: set[str] = set()  # missing docstrings: tests/test_docs.py (it sees inherited ones)

# --- MyST ---------------------------------------------------------------------------------
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

# --- sphinx-gallery -----------------------------------------------------------------------
EXAMPLES = ROOT / "examples" / "gallery"
# Examples are read in file-name order (plot_01_..., plot_02_...); campaign and RL-shield examples
# join as plot_NN_campaign_*.py / plot_NN_rl_*.py with no edit here.
sphinx_gallery_conf = {
    "examples_dirs": str(EXAMPLES),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",  # every plot_*.py is executed at build time
    "within_subsection_order": "FileNameSortKey",
    "only_warn_on_example_error": False,  # an example that raises fails the build
    "remove_config_comments": True,
    "download_all_examples": False,
    "matplotlib_animations": False,
    "image_scrapers": ("matplotlib",),
    "reset_modules": ("matplotlib",),
    "plot_gallery": "True",
    "show_memory": False,
    "min_reported_time": 1.0,
    "parallel": True,  # as many examples at once as sphinx's -j (.ci/docs: -j auto); they share no files
}


# --- project names as the module sees them --------------------------------------------------
def _resolve_in_context(app, env, node, contnode):
    """Resolve a reference the way Python would resolve the name in the docstring's module.

    ``:class:`ParameterError``` in ``safewing.barriers.base`` (which imports it) and
    ``safewing.filters.FilterResult`` (a re-export) both point at the object's home page
    (``safewing.errors.ParameterError``, ``safewing.filters.safety_filter.FilterResult``).
    Only objects that import and have a documented home are resolved; anything else stays a
    warning (an error under ``-W``).
    """
    import importlib

    from sphinx.util.nodes import make_refnode

    if node.get("refdomain") != "py":
        return None
    target = node["reftarget"].lstrip(".~")
    domain = env.get_domain("py")
    scopes = [node.get("py:module")] if node.get("py:module") else []
    if node.get("py:class") and node.get("py:module"):
        scopes.insert(0, f"{node['py:module']}.{node['py:class']}")
    # The docstring's own home ("...:docstring of safewing.sim.simulate"): its module and class.
    source = str(node.source or "")
    if "docstring of " in source:
        home_parts = source.rsplit("docstring of ", 1)[1].split(":")[0].split(".")
        scopes += [".".join(home_parts[:cut]) for cut in range(len(home_parts), 1, -1)]
    candidates = [target] + [f"{scope}.{target}" for scope in scopes]
    # Last, a bare name of the curated API (``SafetyFilter`` -> ``safewing.SafetyFilter``).
    candidates.append(f"safewing.{target}")
    for dotted in candidates:
        obj = _import_dotted(importlib, dotted)
        if obj is None:
            continue
        for home in _homes(obj, dotted):
            if home in domain.objects:
                entry = domain.objects[home]
                return make_refnode(app.builder, node["refdoc"], entry.docname, entry.node_id, contnode, home)
    return None


def _homes(obj, dotted):
    """Documented names an object may have: its own ``module.qualname``, else (constants) the
    names of the project's modules that hold that very object."""
    module = getattr(obj, "__module__", None)
    qualname = getattr(obj, "__qualname__", None)
    if isinstance(module, str) and module.startswith("safewing") and isinstance(qualname, str):
        return [f"{module}.{qualname}"]
    name = dotted.rsplit(".", 1)[-1]
    return sorted(
        f"{mod_name}.{name}"
        for mod_name, mod in list(sys.modules.items())
        if mod_name.startswith("safewing") and getattr(mod, name, None) is obj
    )


def _import_dotted(importlib, dotted):
    """The object at a dotted path (module, then attributes), or None."""
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        try:
            for attr in parts[cut:]:
                obj = getattr(obj, attr)
        except AttributeError:
            return None
        return obj
    return None


def _skip_foreign(app, what, name, obj, skip, options):
    """Module pages document the module's own objects, not what it imported (cKDTree, ...)."""
    module = getattr(obj, "__module__", None)
    if what == "module" and isinstance(module, str) and not module.startswith("safewing"):
        return True
    return None


def setup(app):
    app.connect("missing-reference", _resolve_in_context)
    app.connect("autodoc-skip-member", _skip_foreign)


# --- HTML ---------------------------------------------------------------------------------
html_theme = "furo"
html_title = f"safewing {release}"
html_static_path: list[str] = []
html_show_sourcelink = False
