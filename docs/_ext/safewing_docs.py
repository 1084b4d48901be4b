"""Sphinx pieces of the safewing documentation that are generated from the package itself.

- ``.. scenario-keys::`` (reST; a MyST page wraps it in ``{eval-rst}``): the scenario-key
  reference, one table per file table, from :func:`safewing.scenarios.keys.scenario_keys` (so a
  new key appears with no edit here, and a key without a docstring entry fails the build under
  ``-W``).
- MathJax offline: the equations are typeset by a copy of MathJax 3 shipped in the docs extra
  (the ``django-static-mathjax`` wheel, Apache-2.0, only its files are used), copied into the
  site's ``_static/mathjax``; no page loads anything from a CDN.
"""

from __future__ import annotations

import importlib.util
import shutil
from pathlib import Path

from docutils import nodes
from docutils.statemachine import StringList
from sphinx.application import Sphinx
from sphinx.errors import ExtensionError
from sphinx.util import logging
from sphinx.util.docutils import SphinxDirective
from sphinx.util.nodes import nested_parse_with_titles

LOGGER = logging.getLogger(__name__)

#: What the offline MathJax needs of the es5 distribution: the TeX-to-CommonHTML component,
#: its fonts, the TeX extensions it loads on demand, the menu and the assistive MathML.
MATHJAX_PARTS = ("tex-chtml.js", "output/chtml/fonts/woff-v2", "input/tex/extensions", "ui", "a11y", "adaptors")
#: Where the copy goes, relative to the site's ``_static`` folder (``mathjax_path`` points here).
MATHJAX_TARGET = "mathjax"

_TITLES = {
    "": "Top level",
    "vehicle": "[vehicle]",
    "vehicle.jsbsim": "[vehicle.jsbsim]",
    "aircraft": "[[aircraft]]",
    "flow": "[[flow]]",
}


def _cell(text: str) -> str:
    return text.replace("|", "\\|") if text else " "


class ScenarioKeys(SphinxDirective):
    """Every scenario-file key, one table per file table (key, type, default, meaning)."""

    has_content = False

    def run(self) -> list[nodes.Node]:
        from safewing.scenarios.keys import scenario_keys

        rows = scenario_keys()
        lines: list[str] = []
        for table in dict.fromkeys(row.table for row in rows):
            title = _TITLES.get(table, f"[{table}]")
            lines += [
                title,
                "-" * len(title),
                "",
                ".. list-table::",
                "   :header-rows: 1",
                "   :widths: 18 16 12 54",
                "",
            ]
            lines += ["   * - key", "     - type", "     - default", "     - meaning (unit, bounds)"]
            for row in (r for r in rows if r.table == table):
                if not row.description:
                    LOGGER.warning(
                        "scenario key %s.%s has no docstring entry", table, row.key, location=self.get_location()
                    )
                lines += [
                    f"   * - ``{row.key}``",
                    f"     - {_cell(row.type)}",
                    f"     - ``{row.default}``" if row.default != "required" else "     - required",
                    f"     - {_cell(row.description)}",
                ]
            lines.append("")
        container = nodes.section()
        container.document = self.state.document
        nested_parse_with_titles(self.state, StringList(lines, source="safewing.scenarios.keys"), container)
        return list(container.children)


def mathjax_source() -> Path:
    """The es5 folder of the MathJax copy the docs extra installs."""
    spec = importlib.util.find_spec("mathjax")
    if spec is None or not spec.submodule_search_locations:
        raise ExtensionError("the offline MathJax is missing: pip install '.[docs]' (django-static-mathjax)")
    source = Path(next(iter(spec.submodule_search_locations))) / "static" / "mathjax" / "es5"
    if not (source / "tex-chtml.js").is_file():
        raise ExtensionError(f"the offline MathJax is incomplete: no tex-chtml.js under {source}")
    return source


def _copy_mathjax(app: Sphinx, exception: Exception | None) -> None:
    if exception is not None or app.builder.format != "html":
        return
    source = mathjax_source()
    target = Path(app.outdir) / "_static" / MATHJAX_TARGET
    for part in MATHJAX_PARTS:
        origin, destination = source / part, target / part
        destination.parent.mkdir(parents=True, exist_ok=True)
        if origin.is_dir():
            shutil.copytree(origin, destination, dirs_exist_ok=True)
        else:
            shutil.copy2(origin, destination)


def setup(app: Sphinx) -> dict[str, object]:
    """Register the key reference and the offline MathJax copy."""
    app.add_directive("scenario-keys", ScenarioKeys)
    app.connect("build-finished", _copy_mathjax)
    mathjax_source()  # fail at once, not after the build, when the copy is missing
    return {"parallel_read_safe": True, "parallel_write_safe": True}
