"""docs/coming_from.md's snippets, run exactly as written: the CARLA user's first lines and the torchrl
user's, in mjdrive."""

import re
from pathlib import Path

import numpy as np

import mjdrive  # noqa: F401
from mjdrive.semantics import SemanticClass

DOC = Path(__file__).resolve().parent.parent / "docs" / "coming_from.md"


def run_snippet(name: str) -> dict:
    """The names the python block marked ``<!-- snippet: name -->`` defines, after running it."""
    match = re.search(rf"<!-- snippet: {name} -->\n```python\n(.*?)```", DOC.read_text(), re.S)
    assert match, f"docs/coming_from.md has no snippet {name!r}"
    names: dict = {}
    exec(compile(match.group(1), f"{DOC.name}:{name}", "exec"), names)  # noqa: S102
    return names


def test_the_carla_snippet_drives_and_sees_the_road():
    out = run_snippet("carla")
    assert 4.0 < out["speed"] < 15.0                      # half throttle for 3 s from a standstill
    assert out["depth_m"].shape == out["classes"].shape == (128, 128)
    classes = out["classes"]
    assert (classes == SemanticClass.ROAD).mean() > 0.05       # the street ahead
    assert (classes[-1] == SemanticClass.EGO).mean() > 0.5     # the car's own bonnet along the bottom row
    assert {SemanticClass.SIDEWALK, SemanticClass.BUILDING} <= set(np.unique(classes).tolist())
    assert np.isfinite(out["depth_m"]).all() and out["depth_m"].min() > 0.0
    assert abs(out["state"].d[0]) < 1.0 and out["state"].s[0] > 5.0   # still in its lane, moved forward


def test_the_torchrl_snippet_rolls_out_two_worlds():
    out = run_snippet("torchrl")
    assert tuple(out["rewards"].shape) == (2, 20, 1)
    assert tuple(out["observation"].shape) == (2, 20, 25)
    assert not (out["observation"][0] == out["observation"][1]).all()   # two worlds, two episodes
