"""Issue 10 end to end: another rig fits and obeys commands; a static wrapper joint changes nothing."""
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from mimic import MotionModel
from mimic.evaluation.evaluate import evaluate_bvh_channels
from mimic.evaluation.metrics import command_latencies
from mimic.formats import read_inputs
from mimic.formats.bvh import BVHRenderer, read_bvh, write_bvh
from mimic.formats.bvh import variants as V

from reactidle import reactidle_paths

CMU = Path(str(resources.files("mimic") / "data" / "cmu"))
WALKS = [CMU / f for f in ("142_02.bvh", "142_03.bvh", "142_08.bvh", "142_09.bvh", "142_11.bvh")]


@pytest.mark.slow
def test_reactidle_fits_with_both_labels_requestable_and_reached():
    genuine, acted = reactidle_paths()
    m = MotionModel().fit(read_inputs([genuine, acted]))
    names = m.label_names_
    assert sorted(names) == ["idle_acted_003_reactidle_mit", "idle_genuine_003_reactidle_mit"]
    for n in names:
        m.label_id(n)                                     # requestable: raises otherwise
    info = m.info()
    assert info["unreachable_labels"] == {} and info["source"]["travel_joint"] == "pelvis"
    g, a = "idle_genuine_003_reactidle_mit", "idle_acted_003_reactidle_mit"
    tl = m.synthesize(90, [(1.0, g), (30.0, a), (60.0, g)], seed=0)
    lat = command_latencies(tl.command, tl.label, tl.fps)
    assert [names[d["label"]] for d in lat] == [g, a, g]
    assert all(d["latency_s"] is not None for d in lat)          # each label is shown after its command


def _fit(paths, labels):
    return MotionModel().fit(read_inputs(paths, labels_csv=labels))


def _figures(model, seconds=60.0):
    cmds = [(5.0 + 10 * k, model.label_names_[k % len(model.label_names_)]) for k in range(int(seconds // 10))]
    tl = model.synthesize(seconds, cmds, seed=2)
    ch = BVHRenderer(model.source()).render(tl)
    q = evaluate_bvh_channels(model, ch, tl)
    return tl, ch, q


@pytest.mark.slow
def test_static_wrapper_walks_on_like_the_plain_rig(tmp_path):
    """The CMU walks under a static wrapper joint: the same figures as the plain rig (within 10 %), and the
    character walks on: net travel over 60 s is at least half the source's mean speed × 60 s."""
    plain_dir, wrap_dir = tmp_path / "plain", tmp_path / "wrapped"
    plain_dir.mkdir(), wrap_dir.mkdir()
    for p in WALKS:
        sk, ch, ft = read_bvh(p)
        write_bvh(plain_dir / p.name, sk, ch, ft)
        write_bvh(wrap_dir / p.name, *V.static_wrapper(sk, ch), ft)
    labels = CMU / "labels.csv"
    res = {}
    for name, d in (("plain", plain_dir), ("wrapped", wrap_dir)):
        model = _fit(sorted(d.glob("*.bvh")), labels)
        tl, ch, q = _figures(model)
        res[name] = (model, tl, ch, q)
    mw, tlw, chw, qw = res["wrapped"]
    mp, tlp, chp, qp = res["plain"]
    assert mw.info()["source"]["travel_joint"] == "Hips" and mw.info()["source"]["static_joints_above"] == ["Reference"]
    for key in ("acceleration", "jerk"):
        a, b = qw[key]["transition"]["ratio"]["p99.9"], qp[key]["transition"]["ratio"]["p99.9"]
        assert abs(a - b) <= 0.1 * b, (key, a, b)
    for a, b in ((qw["foot_skating"]["ratio"], qp["foot_skating"]["ratio"]), (qw["root"]["max_ratio"], qp["root"]["max_ratio"])):
        assert abs(a - b) <= 0.1 * b
    assert qw["root"]["joint"] == "Hips" and qw["root"]["jumps"] == 0
    # net travel of the travel joint over the 60 s against the source's mean speed
    from mimic.evaluation.evaluate import mocap_rig
    skel, rig = mocap_rig(mw)
    P = rig.positions(chw)[:, rig.travel]
    S = rig.positions(mw.source_["channels"])[:, rig.travel]
    dist = sum(np.linalg.norm(np.diff(S[a:b, [0, 2]], axis=0), axis=1).sum()
               for a, b in zip(mw.clip_starts_, mw.clip_stops_))
    mean_speed = dist / (len(S) / mw.fps_)
    net = np.linalg.norm(P[-1, [0, 2]] - P[0, [0, 2]])
    assert net >= 0.5 * mean_speed * 60.0, (net, mean_speed * 60)
