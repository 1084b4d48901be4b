"""Adapters to other tools, built on safewing's public API.

* :mod:`safewing.adapters.bluesky_bridge`: units and frames between safewing and BlueSky, a
  headless BlueSky session, reading BlueSky's traffic arrays as safewing states.
* ``safewing.adapters.bluesky_plugin``: safewing as a BlueSky conflict-resolution method
  (``PLUGINS LOAD SAFEWING``, ``RESO SAFEWING``); a plugin file that BlueSky imports, safewing
  does not (docs/comparison.md documents it).
"""

from pathlib import Path

__all__ = ["bluesky_plugin_path"]


def bluesky_plugin_path() -> Path:
    """The BlueSky plugin file; copy or link it into BlueSky's ``plugins`` folder to use it."""
    return Path(__file__).with_name("bluesky_plugin.py")
