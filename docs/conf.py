"""Sphinx configuration of the ship_motion_predictor documentation (MyST markdown)."""

project = "ship_motion_predictor"
author = "ship_motion_predictor contributors"
copyright = "2026, ship_motion_predictor contributors"
release = version = "0.1.0"

extensions = ["myst_parser"]
source_suffix = {".md": "markdown"}
root_doc = "index"
# _params_<node>.md are included by the node pages, not pages of their own
exclude_patterns = ["_build", "**/_params_*.md"]

myst_heading_anchors = 3
myst_enable_extensions = ["dollarmath"]
nitpicky = True
suppress_warnings = []

html_theme = "alabaster"
html_static_path = []
html_title = "ship_motion_predictor"
