"""Write the standalone scene files assets/scenes/{town,highway}.xml from the generators.

The files are checked in so that users can open them without Python
(``python -m mujoco.viewer --mjcf=assets/scenes/town.xml``); tests/test_scene.py
keeps them equal to what the generators make. Rerun after changing roads or scenes:

    python scripts/export_scenes.py
"""

from __future__ import annotations

import mjdrive  # noqa: F401  (sets MUJOCO_GL before MuJoCo loads)
from mjdrive.files import write_text_atomically
from mjdrive.paths import SCENES_DIR
from mjdrive.roads import NETWORKS
from mjdrive.scene import scene_xml


def main() -> None:
    SCENES_DIR.mkdir(parents=True, exist_ok=True)
    print(f"{'scene':10s} {'file':32s} {'bytes':>8s}")
    for name in sorted(NETWORKS):
        path = SCENES_DIR / f"{name}.xml"
        text = scene_xml(name)
        write_text_atomically(path, text)
        print(f"{name:10s} {str(path.relative_to(SCENES_DIR.parent.parent)):32s} {len(text):8d}")
    print("rerun: python scripts/export_scenes.py")


if __name__ == "__main__":
    main()
