"""glTF 2.0 export of mocap (mimic.formats.gltf): structure, kinematics on rig variants, the Khronos
validator, and Blender's importer against Blender's own BVH import of the same motion."""
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mimic.errors import MimicError
from mimic.formats.bvh import BVHAdapter, Skeleton, forward_kinematics, read_bvh
from mimic.formats.gltf import gltf_document, write_gltf
from mimic.ops import rotations as rot
from mimic.ops.skeleton import up_matrix

pygltflib = pytest.importorskip("pygltflib")

ROOT = Path(__file__).resolve().parents[2]
FIX = ROOT / "tests" / "fixtures"
CMU = ROOT / "src" / "mimic" / "data" / "cmu"
VALIDATOR = ROOT / "tools" / "gltf" / "validate.mjs"
SHARED_MOCAP = Path(os.environ.get("MIMIC_SHARED_DATA", ROOT.parent / "shared" / "data")) / "mocap"
ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")


# --------------------------------------------------------------------------- reading a glTF back (numpy)

def accessor(doc, blob: bytes, i: int) -> np.ndarray:
    a = doc.accessors[i]
    v = doc.bufferViews[a.bufferView]
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[a.type]
    assert a.componentType == pygltflib.FLOAT
    start = (v.byteOffset or 0) + (a.byteOffset or 0)
    return np.frombuffer(blob, dtype="<f4", count=a.count * width, offset=start).reshape(a.count, width)


def load(path: Path):
    doc = pygltflib.GLTF2().load(str(path))
    if path.suffix == ".gltf":
        doc.convert_buffers(pygltflib.BufferFormat.BINARYBLOB)
    return doc, doc.binary_blob()


def world_positions(doc, blob) -> tuple[list[str], np.ndarray]:
    """Node names and world positions (T, nodes, 3) of every node, from the animation's TRS (numpy FK)."""
    n = len(doc.nodes)
    anim = doc.animations[0]
    T = doc.accessors[anim.samplers[0].input].count
    R = np.tile(np.eye(3), (T, n, 1, 1))
    t = np.zeros((T, n, 3))
    for k, node in enumerate(doc.nodes):
        if node.rotation is not None:
            x, y, z, w = node.rotation
            R[:, k] = rot.Q2R(np.array([w, x, y, z]))
        if node.translation is not None:
            t[:, k] = node.translation
    for ch in anim.channels:
        out = accessor(doc, blob, anim.samplers[ch.sampler].output).astype(np.float64)
        if ch.target.path == "rotation":
            R[:, ch.target.node] = rot.Q2R(out[:, [3, 0, 1, 2]])
        else:
            t[:, ch.target.node] = out
    parent = {c: k for k, node in enumerate(doc.nodes) for c in node.children}
    G = np.empty_like(R)
    P = np.empty_like(t)
    done = set()

    def visit(k):
        if k in done:
            return
        p = parent.get(k)
        if p is None:
            G[:, k], P[:, k] = R[:, k], t[:, k]
        else:
            visit(p)
            G[:, k] = G[:, p] @ R[:, k]
            P[:, k] = P[:, p] + (G[:, p] @ t[:, k, :, None])[..., 0]
        done.add(k)

    for k in range(n):
        visit(k)
    return [node.name for node in doc.nodes], P


# --------------------------------------------------------------------------- rig variants

def random_rig(seed: int, n_joints: int = 7, wrapper: bool = False, six: bool = True):
    """A random hierarchy: every Euler order, 0-3 rotation channels, 6-channel joints, optionally a
    static wrapper root (no channels) around the moving one; with random channel values."""
    rng = np.random.default_rng(seed)
    names, parents, chans = [], [], []
    if wrapper:
        names.append("wrapper")
        parents.append(-1)
        chans.append([])
    for j in range(n_joints):
        names.append(f"j{j}")
        first = wrapper and j == 0
        parents.append(-1 if (j == 0 and not wrapper) else (0 if first else int(rng.integers(len(names) - 1))))
        order = ORDERS[(seed + j) % 6]
        k = 3 if j == 0 else int(rng.integers(0, 4))
        rots = [f"{a}rotation" for a in order[:k]]
        pos = ["Xposition", "Yposition", "Zposition"] if (j == 0 or (six and rng.random() < 0.4)) else []
        chans.append(pos + rots if rng.random() < 0.5 else rots + pos)
    J = len(names)
    offsets = rng.normal(size=(J, 3)) * 5
    offsets[0] = [0, 0, 0] if not wrapper else [3, 0, -2]
    skel = Skeleton(names=names, parents=parents, offsets=offsets, channels=chans,
                    end_parents=[J - 1], end_offsets=[[0, 2.0, 0]])
    T = 12
    ch = np.empty((T, skel.n_channels))
    for j in range(J):
        for m, c in enumerate(chans[j]):
            col = skel.channel_starts[j] + m
            ch[:, col] = (np.cumsum(rng.normal(size=T)) * (40 if "rotation" in c else 2))
    return skel, ch


def rigs():
    out = {"tiny": read_bvh(FIX / "tiny.bvh")[:2], "odd": read_bvh(FIX / "odd.bvh")[:2]}
    skel, ch = read_bvh(CMU / "142_02.bvh")[:2]
    out["cmu"] = (skel, ch[:30])
    for s in range(6):
        out[f"random{s}"] = random_rig(s, wrapper=(s % 2 == 1), six=(s % 3 != 0))
    return out


RIGS = rigs()


@pytest.mark.parametrize("name", sorted(RIGS))
@pytest.mark.parametrize("up", ["y", "z"])
def test_node_kinematics_match_bvh_forward_kinematics(name, up, tmp_path):
    """Composing the glTF's animated TRS gives the BVH's joint and end-site positions (turned Y-up)."""
    skel, ch = RIGS[name]
    out = tmp_path / "m.glb"
    write_gltf(out, skel, ch, 30.0, up=up)
    doc, blob = load(out)
    names, P = world_positions(doc, blob)
    want = forward_kinematics(skel, ch, include_end_sites=True) @ up_matrix(up).T
    E = len(skel.end_parents)
    assert names[:skel.n_joints] == skel.names
    assert names[skel.n_joints:skel.n_joints + E] == [f"{skel.names[p]}_end" for p in skel.end_parents]
    scale = max(1.0, float(np.abs(want).max()))
    assert np.abs(P[:, :skel.n_joints + E] - want).max() <= 2e-6 * scale


def test_document_structure():
    skel, ch = RIGS["cmu"]
    fps = 30.0
    doc = gltf_document(skel, ch, fps, extras={"labels": ["a"] * len(ch)})
    blob = doc.binary_blob()
    # hierarchy: the BVH's parents
    parent = {c: k for k, node in enumerate(doc.nodes) for c in node.children}
    assert [parent.get(j, -1) for j in range(skel.n_joints)] == skel.parents
    assert doc.scenes[0].nodes == [0]
    # one skin over the joints; inverse bind matrices undo the rest pose
    skin = doc.skins[0]
    assert skin.joints == list(range(skel.n_joints))
    ibm = accessor(doc, blob, skin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)
    rest = forward_kinematics(skel, np.zeros((1, skel.n_channels)))[0]
    assert np.allclose(ibm[:, :3, 3], -rest, atol=1e-4) and np.allclose(ibm[:, :3, :3], np.eye(3))
    # one animation: a rotation channel per joint, translation for the joint with position channels
    anim = doc.animations[0]
    paths = [(c.target.node, c.target.path) for c in anim.channels]
    assert sorted(j for j, p in paths if p == "rotation") == list(range(skel.n_joints))
    assert [j for j, p in paths if p == "translation"] == [0]
    times = accessor(doc, blob, anim.samplers[0].input)[:, 0]
    assert np.allclose(times, np.arange(len(ch)) / fps, atol=1e-6)
    assert anim.extras["fps"] == fps and anim.extras["frames"] == len(ch) and anim.extras["labels"][0] == "a"
    # quaternions are unit and sign-continuous
    for c in anim.channels:
        if c.target.path == "rotation":
            q = accessor(doc, blob, anim.samplers[c.sampler].output)
            assert np.allclose(np.linalg.norm(q, axis=1), 1, atol=1e-6)
            assert np.all(np.sum(q[1:] * q[:-1], axis=1) >= 0)


def test_glb_and_gltf_hold_the_same_document_and_bytes_repeat(tmp_path):
    skel, ch = RIGS["tiny"]
    write_gltf(tmp_path / "a.glb", skel, ch, 25.0)
    write_gltf(tmp_path / "b.glb", skel, ch, 25.0)
    write_gltf(tmp_path / "c.gltf", skel, ch, 25.0)
    assert (tmp_path / "a.glb").read_bytes() == (tmp_path / "b.glb").read_bytes()
    json.loads((tmp_path / "c.gltf").read_text())
    _, Pa = world_positions(*load(tmp_path / "a.glb"))
    _, Pc = world_positions(*load(tmp_path / "c.gltf"))
    assert np.array_equal(Pa, Pc)


def test_bad_input_is_a_mimic_error_and_leaves_nothing(tmp_path):
    skel, ch = RIGS["tiny"]
    with pytest.raises(MimicError, match="channel values"):
        write_gltf(tmp_path / "x.glb", skel, ch[:, :3], 30.0)
    with pytest.raises(MimicError, match=".glb or .gltf"):
        write_gltf(tmp_path / "x.fbx", skel, ch, 30.0)
    assert list(tmp_path.iterdir()) == []


def test_bvh_adapter_renders_glb_like_bvh(tmp_path):
    """The BVH adapter's .glb of a timeline has the joint positions of its .bvh of the same timeline."""
    fs = BVHAdapter().read(CMU / "142_02.bvh")
    from mimic.formats.base import Source
    from mimic.timeline import Timeline

    T = 40
    tl = Timeline(fps=fs.fps, pos=np.arange(T, dtype=float) + 5, prev_pos=np.full(T, np.nan),
                  blend=np.zeros(T, np.float32), cluster=np.zeros(T, np.int32), label=np.zeros(T, np.int32),
                  command=-np.ones(T, np.int32), label_names=fs.label_names, clip_names=fs.clip_names,
                  clip_starts=fs.clip_starts, clip_stops=fs.clip_stops)
    BVHAdapter().render(Source.of(fs), tl, tmp_path / "o.glb")
    BVHAdapter().render(Source.of(fs), tl, tmp_path / "o.bvh")
    skel, ch, _ = read_bvh(tmp_path / "o.bvh")
    names, P = world_positions(*load(tmp_path / "o.glb"))
    want = forward_kinematics(skel, ch)
    assert np.abs(P[:, :skel.n_joints] - want).max() < 1e-3        # the BVH text has 6 decimals
    doc, _ = load(tmp_path / "o.glb")
    assert doc.animations[0].extras["labels"] == [fs.label_names[0]] * T


@pytest.mark.slow
@pytest.mark.skipif(not SHARED_MOCAP.is_dir(), reason="../shared/data/mocap is not present (dev data)")
def test_every_shared_mocap_set_exports(tmp_path):
    """Every rig of ../shared/data/mocap (CMU, ReActIdle: 6-channel joints, mixed orders, metres)."""
    for p in sorted(SHARED_MOCAP.rglob("*.bvh")):
        skel, ch, _ = read_bvh(p)
        ch = ch[:20]
        write_gltf(tmp_path / "x.glb", skel, ch, 30.0)
        names, P = world_positions(*load(tmp_path / "x.glb"))
        want = forward_kinematics(skel, ch, include_end_sites=True)
        assert np.abs(P[:, :want.shape[1]] - want).max() <= 2e-6 * max(1.0, float(np.abs(want).max())), p.name


# --------------------------------------------------------------------------- external checkers

def _validator_ready() -> bool:
    return shutil.which("node") is not None and (ROOT / "tools" / "gltf" / "node_modules" / "gltf-validator").is_dir()


def validate(*paths: Path) -> list[dict]:
    res = subprocess.run(["node", str(VALIDATOR), *map(str, paths)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    return [json.loads(line) for line in res.stdout.splitlines() if line.strip()]


@pytest.mark.skipif(not _validator_ready(), reason="node and tools/gltf/node_modules/gltf-validator are needed "
                    "(npm install --prefix tools/gltf; .ci/run does it)")
def test_khronos_validator_reports_no_errors_on_rig_variants(tmp_path):
    paths = []
    for name in ("tiny", "odd", "random1", "random4"):
        for up in ("y", "z"):
            skel, ch = RIGS[name]
            for suffix in (".glb", ".gltf"):
                p = tmp_path / f"{name}_{up}{suffix}"
                write_gltf(p, skel, ch, 30.0, up=up)
                paths.append(p)
    for p, rep in zip(paths, validate(*paths)):
        assert rep["issues"]["numErrors"] == 0 and rep["issues"]["numWarnings"] == 0, (p.name, rep["issues"])


# --------------------------------------------------------------------------- the bundled walks, end to end

@pytest.fixture(scope="module")
def walks_synth(tmp_path_factory):
    """`mimic fit` of the bundled walks and `mimic synth` of one timeline to .glb, .gltf and .bvh."""
    from runner import run_cli

    d = tmp_path_factory.mktemp("walks")
    labels = CMU / "labels.csv"
    files = [CMU / f for f in ("142_02.bvh", "142_03.bvh", "142_08.bvh", "142_09.bvh", "142_11.bvh")]
    r = run_cli("fit", *files, "--labels", labels, "-o", d / "walks.npz", "-q")
    assert r.returncode == 0, r.stderr
    for suffix in (".glb", ".gltf", ".bvh"):
        r = run_cli("synth", d / "walks.npz", "-o", d / f"walk{suffix}", "--seconds", "12", "--seed", "3",
                    "--command", "happy@4", "-q")
        assert r.returncode == 0, r.stderr
    return d


@pytest.mark.slow
@pytest.mark.skipif(not _validator_ready(), reason="node and tools/gltf/node_modules/gltf-validator are needed")
def test_validator_on_synthesized_walks(walks_synth):
    for rep in validate(walks_synth / "walk.glb", walks_synth / "walk.gltf"):
        assert rep["issues"]["numErrors"] == 0, rep["issues"]
        assert rep["info"]["animationCount"] == 1


def blender_env() -> dict:
    """This environment without our Python's traces: Blender embeds its own Python and takes its home
    from PYTHONPATH / PYTHONHOME and the first python3 on PATH (a virtualenv or pyenv would hide its numpy)."""
    prefixes = {os.path.realpath(p) for p in (sys.prefix, sys.base_prefix)}
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "PYENV", "VIRTUAL_ENV"))}
    env["PATH"] = os.pathsep.join(d for d in os.environ.get("PATH", "").split(os.pathsep)
                                  if d and ".pyenv" not in d
                                  and not any(os.path.realpath(d).startswith(p) for p in prefixes))
    return env


def blender(path: Path) -> dict:
    res = subprocess.run(["blender", "-b", "--factory-startup", "--python", str(ROOT / "tools" / "blender_check.py"),
                          "--", str(path), "30"], capture_output=True, text=True, timeout=600, env=blender_env())
    line = next((ln for ln in res.stdout.splitlines() if ln.startswith("BLENDER-JSON ")), None)
    assert line is not None, res.stdout[-2000:] + res.stderr[-2000:]
    return json.loads(line.split(" ", 1)[1])


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("blender") is None, reason="Blender is not installed (apt-get install blender)")
def test_blender_imports_glb_like_the_bvh(walks_synth):
    """Blender headless: same bones, frame count and root travel (within 1e-4) as its import of the BVH."""
    bvh = blender(walks_synth / "walk.bvh")
    for suffix in (".glb", ".gltf"):
        g = blender(walks_synth / f"walk{suffix}")
        assert g["bones"] == bvh["bones"] and len(g["bones"]) == 31
        assert g["frames"] == bvh["frames"] == 360
        A, B = np.array(bvh["root_track"]), np.array(g["root_track"])
        travel_a, travel_b = A - A[0], B - B[0]
        assert np.abs(travel_a - travel_b).max() <= 1e-4, np.abs(travel_a - travel_b).max()
        assert np.abs(A - B).max() <= 1e-4
        assert np.linalg.norm(travel_a[-1]) > 10          # the character walked somewhere
