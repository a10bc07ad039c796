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
    # the character walks on: over the 60 s it covers the source's mean speed × 60 s of path (it does not
    # stand or shuttle in place) ...
    from mimic.evaluation.evaluate import mocap_rig
    skel, rig = mocap_rig(mw)
    P = rig.positions(chw)[:, rig.travel]
    S = rig.positions(mw.source_["channels"])[:, rig.travel]
    dist = sum(np.linalg.norm(np.diff(S[a:b, [0, 2]], axis=0), axis=1).sum()
               for a, b in zip(mw.clip_starts_, mw.clip_stops_))
    mean_speed = dist / (len(S) / mw.fps_)
    path = np.linalg.norm(np.diff(P[:, [0, 2]], axis=0), axis=1).sum()
    assert path >= 0.9 * mean_speed * 60.0, (path, mean_speed * 60)
    # ... and a jump never pulls it back: a clip played twice, the second pass entered by a blend from the
    # end of the first, goes on from where the first ended and covers the same ground again
    from fixture_models import frameset_timeline
    from mimic.formats.base import Source

    n = int(mw.clip_stops_[0])
    pos = np.concatenate([np.arange(n), np.arange(n)]).astype(float)
    prev = np.full(2 * n, np.nan)
    blend = np.zeros(2 * n)
    prev[n:n + 6] = n - 1
    blend[n:n + 6] = 1 - (np.arange(6) + 1) / 7
    src = mw.source()
    fsrc = type("FS", (), {"fps": mw.fps_, "label_names": mw.label_names_, "clip_names": mw.clip_names_,
                           "clip_starts": mw.clip_starts_, "clip_stops": mw.clip_stops_})
    R = rig.positions(BVHRenderer(src).render(frameset_timeline(fsrc, pos, prev, blend)))[:, rig.travel]
    one = np.linalg.norm(R[n - 1, [0, 2]] - R[0, [0, 2]])
    assert np.linalg.norm(R[n, [0, 2]] - R[n - 1, [0, 2]]) < 0.02 * one          # no teleport back
    again = np.linalg.norm(R[-1, [0, 2]] - R[n - 1, [0, 2]])
    assert one > 10.0 and abs(again - one) < 0.1 * one                            # the second pass goes on
