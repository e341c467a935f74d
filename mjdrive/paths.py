"""Where the MJCF assets live, so code never builds paths by hand."""

from __future__ import annotations

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
ASSETS_DIR = REPO_ROOT / "assets"
CAR_XML = ASSETS_DIR / "vehicles" / "car.xml"
CONE_XML = ASSETS_DIR / "props" / "cone.xml"
SCENES_DIR = ASSETS_DIR / "scenes"
