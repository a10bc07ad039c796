"""What the viewer is told about a model's inputs (mimic.inputs.live.ModelInputs.describe), scrubbing,
and the sector names (mimic.inputs.quantise.sector_title)."""
import numpy as np

from fixture_models import styles_frameset
from mimic import MotionModel
from mimic.inputs.live import ModelInputs, ScrubSymboliser
from mimic.inputs.quantise import pointer_sector, sector_title


def test_sector_titles_name_the_screen_direction():
    assert [sector_title(k, 4) for k in range(4)] == ["up-right", "up-left", "down-left", "down-right"]
    assert [sector_title(k, 2) for k in range(2)] == ["up", "down"]
    assert sector_title(0, 8) == "right / up-right" and sector_title(2, 8) == "up / up-left"
    for n in range(1, 25):
        names = [sector_title(k, n) for k in range(n)]
        assert len(set(names)) == n
    # the title agrees with where a pointer in that direction lands
    for n in (4, 6, 8):
        for k in range(n):
            a = 2 * np.pi * (k + 0.5) / n
            x, y = 50 + 40 * np.cos(a), 50 - 40 * np.sin(a)         # screen: y down
            assert pointer_sector(x, y, 101, 101, n) == k
            t = sector_title(k, n)
            if np.sin(a) > 0.3:
                assert "up" in t
            if np.sin(a) < -0.3:
                assert "down" in t


def video_like(names):
    fs = styles_frameset()
    fs.label_names = list(names)
    fs.format = "video"
    fs.source_meta = {"width": 40, "height": 30}
    return MotionModel(seed=1).fit(fs)


def test_describe_sector_model_titles_and_unavailable_labels():
    m = video_like(["sector0", "sector1", "sector2"])
    m.symbol_probs_ = m.symbol_probs_.copy()
    m.symbol_probs_[2] = 0                       # sector2 loses its cut points
    m._planner = None
    d = ModelInputs(m).describe()
    assert d["titles"] == {f"sector{k}": sector_title(k, 3) for k in range(3)}
    assert "no cut point" in d["unavailable"]["sector2"] and "sector0" not in d["unavailable"]
    assert d["pointer"] == "sectors" and d["scrub"] == [] and d["gesture"] is False and d["steering"] is None


def test_describe_scrub_gesture_and_never_reached():
    m = video_like(["left", "centre", "right"])
    m._planner = None
    pl = m.planner()
    pl._cache[("goal", 1)] = np.full(len(pl.t_start), np.inf)   # pretend no playable subsequence shows "centre"
    d = ModelInputs(m).describe()
    assert "never reached" in d["unavailable"]["centre"]
    assert d["pointer"] == "scrub" and d["scrub"] == ["left", "right"] and d["gesture"] is True
    sc = ScrubSymboliser(ModelInputs(m))
    assert sc.update(1, 5, 100, 50).label == "left" and sc.update(30, 5, 100, 50) is None
    assert sc.update(99, 5, 100, 50).label == "right" and sc.update(250, 5, 100, 50) is None    # clipped


def test_describe_mocap_steering_table(tmp_path):
    from fixture_models import walk_bvh
    from mimic.formats import read_inputs

    paths = []
    for k, turn in enumerate((60.0, -60.0, 0.0)):
        p = tmp_path / f"w{k}.bvh"
        p.write_text(walk_bvh(300, 1.1, 25.0, turn, seed=k))
        paths.append(p)
    # not mirrored: this synthetic rig's mirror image fits no θ within the smoothness budget (and the
    # table is what is tested here)
    m = MotionModel(seed=0).fit(read_inputs(paths, auto_labels="heading:3", mirror=False))
    d = ModelInputs(m).describe()
    table = {e["label"]: (e["turn"], e["speed"]) for e in d["steering"]["labels"]}
    usable = [n for n in m.label_names_ if n not in d["unavailable"] and n in ModelInputs(m).requestable]
    assert set(table) == set(usable) and table.get("left", (1, None)) == (1, None)
    assert all(t in (-1, 0, 1) for t, _ in table.values())
    assert d["pointer"] is None and d["gesture"] is False
