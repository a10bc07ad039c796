"""Several BVH files in one model: layouts refused, rest skeletons reconciled, one rig reading."""
from pathlib import Path

import numpy as np
import pytest

from mimic.errors import MimicError
from mimic.formats import read_inputs
from mimic.formats.bvh import BVHAdapter, Rig, Skeleton, read_bvh, write_bvh
from mimic.formats.bvh import variants as V

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "src" / "mimic" / "data" / "cmu"
from reactidle import reactidle_paths  # noqa: E402

GENUINE, ACTED = reactidle_paths()


def _fit_args(tmp_path, *inputs):
    return ["fit", *inputs, "-o", tmp_path / "out.npz"]


@pytest.mark.parametrize("case", ["other-rig", "channel-order", "joint-renamed"])
def test_different_skeletons_are_refused_with_one_line_and_exit_2(cli, tmp_path, case):
    walk = DATA / "142_02.bvh"
    skel, ch, ft = read_bvh(walk)
    other = tmp_path / "other.bvh"
    if case == "other-rig":
        other = GENUINE
        want = "142_02.bvh and idle_genuine_003_reactidle_mit.bvh have different skeletons (joint 0 is 'Hips' vs 'pelvis')"
    elif case == "channel-order":
        sk, c = V.reordered(skel, ch, "XYZ")
        write_bvh(other, sk, c, ft)
        want = "joint 'Hips' has channels xposition yposition zposition zrotation yrotation xrotation vs " \
               "xposition yposition zposition xrotation yrotation zrotation"
    else:
        m = skel.to_meta()
        m["names"][5] = "LeftFootX"
        write_bvh(other, Skeleton.from_meta(m), ch, ft)
        want = "joint 5 is 'LeftToeBase' vs 'LeftFootX'"
    r = cli(*_fit_args(tmp_path, walk, other))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mimic: error:") and want in lines[0], r.stderr
    assert not (tmp_path / "out.npz").exists()


def test_other_rest_offsets_are_retargeted_to_one_skeleton_with_one_warning(capsys):
    """ReActIdle's two files: two calibrations of one person (the genuine one 12 % taller).  The second
    file's frames take the first file's bones: rotations and the travel path are kept, the pelvis is
    lowered by the change of its rest height above the feet, so the feet keep their floor."""
    fs = read_inputs([ACTED, GENUINE])
    err = capsys.readouterr().err.strip().splitlines()
    # (on the acted file's bones the genuine feet stand 2 cm, 1.2 % of body height, above the acted floor:
    # the file is moved to one floor without a warning of its own, a shift that small is routine)
    assert len(err) == 1 and err[0].startswith("mimic: warning: idle_genuine_003_reactidle_mit.bvh has "
                                               "other rest offsets than idle_acted"), err
    assert "brought to idle_acted_003_reactidle_mit.bvh's rest skeleton" in err[0]
    assert "the travel joint moves -0.06" in err[0]
    sk0 = Skeleton.from_meta(fs.source_meta["skeleton"])
    assert sk0.to_meta() == read_bvh(ACTED)[0].to_meta()
    rig = Rig.from_meta(sk0, fs.source_meta["rig"])
    a, b = fs.clip_starts[1], fs.clip_stops[1]
    merged = rig.positions(fs.source["channels"][a:b], include_end_sites=True)
    skg, chg, _ = read_bvh(GENUINE)
    own = Rig.detect(skg, chg).positions(chg, include_end_sites=True)
    names = sk0.names
    pelvis = names.index("pelvis")
    np.testing.assert_allclose(merged[:, pelvis, [0, 2]], own[:, pelvis, [0, 2]], atol=1e-9)   # the same path
    assert np.allclose(merged[:, pelvis, 1] - own[:, pelvis, 1], merged[0, pelvis, 1] - own[0, pelvis, 1])
    toes = [sk0.n_joints + e for e, p in enumerate(sk0.end_parents) if names[p] in ("foot.L", "foot.R")]
    floor = lambda P: np.median(P[:, toes, 1])   # noqa: E731
    acted = rig.positions(fs.source["channels"][: fs.clip_stops[0]], include_end_sites=True)
    assert abs(floor(merged) - floor(own)) < 0.03                  # retargeted, the feet stay near their floor
    ankles = [names.index("foot.L"), names.index("foot.R")]       # ... and the contact joints of both files
    low = lambda P: np.mean(np.percentile(P[:, ankles, 1], 2, axis=0))   # noqa: E731   share one floor
    assert abs(low(merged) - low(acted)) < 1e-9
    # the same rotations: bone directions agree, lengths are the first file's
    thigh, shin = names.index("thigh.L"), names.index("shin.L")
    lg = lambda P: np.median(np.linalg.norm(P[:, shin] - P[:, thigh], axis=-1))   # noqa: E731
    assert abs(lg(merged) - lg(acted)) < 1e-3 and lg(own) > lg(acted) + 0.03
    d_own = own[:, shin] - own[:, thigh]
    d_new = merged[:, shin] - merged[:, thigh]
    cos = np.sum(d_own * d_new, axis=1) / np.linalg.norm(d_own, axis=1) / np.linalg.norm(d_new, axis=1)
    assert cos.min() > 0.999
    # the two styles now share a pose space: the pelvis heights of both files overlap
    assert abs(np.median(merged[:, pelvis, 1]) - np.median(acted[:, pelvis, 1])) < 0.03


def test_rest_offsets_without_position_channels_keep_the_feet_on_the_floor(tmp_path, capsys):
    """Longer shins in a second CMU file (its feet reach 0.7 units lower): its frames take the first file's
    bones and its travel joint is lowered by the rest-height change, so its feet stay on its own floor;
    that floor is 0.7 units below the first file's, so the file is then moved up to share one floor."""
    skel, ch, ft = read_bvh(DATA / "142_02.bvh")
    m = skel.to_meta()
    for j, n in enumerate(m["names"]):
        if n in ("LeftLeg", "RightLeg"):
            m["offsets"][j] = (np.array(m["offsets"][j]) * 1.1).tolist()
    write_bvh(tmp_path / "a.bvh", skel, ch, ft)
    write_bvh(tmp_path / "b.bvh", Skeleton.from_meta(m), ch, ft)
    fs = read_inputs([tmp_path / "a.bvh", tmp_path / "b.bvh"])
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "the travel joint moves -0.6" in err[0], err
    assert err[1].startswith("mimic: warning: b.bvh stands on another floor than a.bvh (+0.6")   # 2.9 % of body height
    rig = Rig.from_meta(skel, fs.source_meta["rig"])
    Pa = rig.positions(fs.source["channels"][: fs.clip_stops[0]])
    Pb = rig.positions(fs.source["channels"][fs.clip_starts[1]:])
    feet = [skel.names.index(n) for n in ("LeftToeBase", "RightToeBase")]
    own_b = Rig.detect(Skeleton.from_meta(m), ch).positions(ch)
    assert np.median(own_b[:, feet, 1]) < np.median(Pa[:, feet, 1]) - 0.5        # b's own floor is lower
    assert abs(np.median(Pb[:, feet, 1]) - np.median(Pa[:, feet, 1])) < 0.05      # merged, one floor
    np.testing.assert_allclose(Pb[:, 0, [0, 2]], own_b[:, 0, [0, 2]], atol=1e-9)    # the path is the same


@pytest.mark.parametrize("share, warned", [(0.015, False), (0.05, True)])
def test_a_file_over_another_floor_is_moved_to_the_first_files_and_a_large_move_is_reported(tmp_path, capsys,
                                                                                             share, warned):
    skel, ch, ft = read_bvh(DATA / "142_02.bvh")
    rig = BVHAdapter().read(DATA / "142_02.bvh")
    height = rig.source_meta["rig"]["body_height"]
    raised = ch.copy()
    raised[:, 1] += share * height                    # Y up: the whole take recorded over a higher floor
    write_bvh(tmp_path / "a.bvh", skel, ch, ft)
    write_bvh(tmp_path / "b.bvh", skel, raised, ft)
    capsys.readouterr()
    fs = read_inputs([tmp_path / "a.bvh", tmp_path / "b.bvh"])
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ([f"mimic: warning: b.bvh stands on another floor than a.bvh ({-share * height:+.4g} to it, "
                    f"{share:.1%} of body height): it is moved down by that, so every file shares one floor"]
                   if warned else [])
    b = fs.source["channels"][fs.clip_starts[1]:]
    np.testing.assert_allclose(b[:, 1], ch[:, 1], atol=1e-6)          # back on a's floor
    np.testing.assert_allclose(b[:, 3:], ch[:, 3:], atol=0)            # rotations as they were


def test_files_are_read_with_the_first_files_rig(tmp_path):
    """A second file whose own reading would differ (here: no travel at all) is read like the first."""
    skel, ch, ft = read_bvh(DATA / "142_02.bvh")
    still = ch.copy()
    still[:, :3] = still[0, :3]
    write_bvh(tmp_path / "a.bvh", skel, ch, ft)
    write_bvh(tmp_path / "b.bvh", skel, still, ft)
    assert BVHAdapter().read(tmp_path / "b.bvh").source_meta["rig"]["feet"]
    fs = read_inputs([tmp_path / "a.bvh", tmp_path / "b.bvh"])
    assert fs.source_meta["rig"] == BVHAdapter().read(tmp_path / "a.bvh").source_meta["rig"]
    with pytest.raises(MimicError, match="different skeletons"):
        read_inputs([tmp_path / "a.bvh", GENUINE])


@pytest.mark.parametrize("corrupt, why", [
    (lambda r: r.update(travel=10 ** 6), "names a joint outside the skeleton"),
    (lambda r: r["legs"][0].update(knee=-7), "names a joint outside the skeleton"),
    (lambda r: r.update(up="w"), "has up axis 'w'"),
    (lambda r: r.update(forward=[1.0, 0.0]), "not a unit 3-vector"),
    (lambda r: r.update(local_up=[0.0, 2.0, 0.0]), "not a unit 3-vector"),
    (lambda r: r.update(forward=["a", 0.0, 1.0]), "is not a usable rig"),
    (lambda r: r.update(body_height=float("nan")), "body height"),
    (lambda r: r.pop("legs"), "is not a usable rig"),
])
def test_a_damaged_rig_in_a_model_file_is_one_line_naming_it(tmp_path, corrupt, why):
    """The rig reading a BVH model stores is checked on load: a damaged one is a MimicError naming
    source_meta 'rig', never a traceback from the renderer."""
    import json

    from mimic import MotionModel

    MotionModel(seed=0).fit(read_inputs([DATA / "142_02.bvh"])).save(tmp_path / "m.npz")
    with np.load(tmp_path / "m.npz", allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    meta = json.loads(bytes(data["meta_json"]).decode())
    corrupt(meta["source_meta"]["rig"])
    data["meta_json"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    np.savez(tmp_path / "bad.npz", **data)
    with pytest.raises(MimicError, match="source_meta 'rig'") as err:
        MotionModel.load(tmp_path / "bad.npz")
    assert why in str(err.value) and "\n" not in str(err.value)
