"""The bad-input corpus run through the CLI in-process: every bad case is a clean refusal.

Clean means: exit 2, exactly one ``mimic: error:`` line on stderr, no traceback, and no file left
behind or changed (the case's folder and the shared fixture models are compared before and after).
Valid variants must succeed and write what they promise.  Viewer messages are sent over a live
session: each gets an ``error`` reply that is not ``internal``, and the session keeps working.
"""
import resource
from pathlib import Path

import pytest
from runner import run_cli

from badinputs import cases as C
from badinputs import models

CASES = C.all_cases()
# the fast subset: the first few cases of every group (the rest run with the slow tests)
FAST_PER_GROUP = 4
FAST = set()
_count: dict = {}
for _c in CASES:
    if not _c.slow and _count.get(_c.group, 0) < FAST_PER_GROUP:
        _count[_c.group] = _count.get(_c.group, 0) + 1
        FAST.add(_c.id)
FAST_MESSAGES = {n for n, _ in C.MESSAGES[::4]}


def snapshot(*dirs: Path) -> dict:
    """Every file under ``dirs`` with its inode, size and modification time (a rewrite changes them)."""
    out = {}
    for d in dirs:
        for p in sorted(d.rglob("*")):
            st = p.stat()
            out[str(p)] = (st.st_ino, st.st_size, st.st_mtime_ns) if p.is_file() else "dir"
    return out


def test_the_corpus_is_large_and_covers_every_input_kind():
    groups = {c.group for c in CASES}
    assert {"bvh", "c3d", "video", "landmarks", "wav", "labels", "model", "model-schema", "options",
            "valid"} <= groups
    bad = [c for c in CASES if not c.valid]
    assert len(bad) + len(C.MESSAGES) >= 200
    assert len({c.id for c in CASES}) == len(CASES), "case ids must be unique"
    for group in groups - {"valid"}:
        assert sum(c.group == group for c in bad) >= 10, group


@pytest.mark.parametrize("case", [c if c.id in FAST else pytest.param(c, marks=pytest.mark.slow) for c in CASES],
                         ids=lambda c: c.id)
def test_case(case, tmp_path):
    models.inputs()                     # the shared fixtures exist before the snapshot (models: in build)
    env = C.Env(tmp_path)
    env.out.mkdir()
    built = case.build(env)
    runs = built if isinstance(built[0], list) else [built]
    before = snapshot(tmp_path, models.workdir())
    results = [run_cli(*args) for args in runs]
    after = snapshot(tmp_path, models.workdir())
    if case.valid:
        for args, r in zip(runs, results):
            assert r.returncode == 0, f"{' '.join(map(str, args))}\n{r.stderr}"
        lines = [ln for r in results for ln in r.stderr.splitlines()]
        assert len(lines) == case.warnings and all(ln.startswith("mimic: warning:") for ln in lines), lines
        for name in case.expect:
            assert (env.out / name).exists(), name
        return
    (r,) = results
    err = r.stderr.splitlines()
    assert r.returncode == 2, (r.returncode, r.stderr[-2000:])
    assert "Traceback" not in r.stderr
    assert len(err) == 1 and err[0].startswith("mimic: error: "), r.stderr[-2000:]
    assert len(err[0]) < 500
    assert after == before, "files were left behind or changed: " + ", ".join(
        sorted(set(after) ^ set(before) | {k for k in after if after.get(k) != before.get(k)}))[:500]


@pytest.mark.slow
def test_the_corpus_stays_within_2_gb():
    """Run after the cases (in-process): the test process's peak resident size, cases included."""
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    assert peak_mb < 2048, peak_mb


# --------------------------------------------------------------------------- viewer messages

def _hello(ws):
    from mimic.viewer import messages as M

    msg = M.parse_server(ws.receive_text())
    assert msg.type == "hello"
    return msg


def _until(ws, pred, limit=2000):
    from mimic.viewer import messages as M

    for _ in range(limit):
        m = ws.receive()
        data = m.get("text") if m.get("text") is not None else m.get("bytes")
        msg = M.parse_server(data)
        if pred(msg):
            return msg
    raise AssertionError("no matching message")


@pytest.fixture(scope="module")
def viewer_client():
    from starlette.testclient import TestClient

    from mimic import MotionModel
    from mimic.viewer.server import create_app

    app = create_app(MotionModel.load(models.model_path("bvh")))
    with TestClient(app) as c:
        yield c


@pytest.mark.parametrize("name, data", [(n, d) if n in FAST_MESSAGES else pytest.param(n, d, marks=pytest.mark.slow)
                                        for n, d in C.MESSAGES], ids=[n for n, _ in C.MESSAGES])
def test_viewer_message(viewer_client, name, data):
    from mimic.viewer import messages as M

    with viewer_client.websocket_connect("/ws") as ws:
        _hello(ws)
        (ws.send_bytes if isinstance(data, bytes) else ws.send_text)(data)
        err = _until(ws, lambda m: m.type == "error")
        assert err.code != "internal", (name, err)
        ws.send_text(M.Ping(t=7.0).to_json())
        assert _until(ws, lambda m: m.type == "pong").t == 7.0


def test_viewer_parser_raises_only_protocol_errors():
    from mimic.viewer import messages as M

    for name, data in C.MESSAGES:
        try:
            M.parse_client(data)
        except M.ProtocolError as exc:
            assert exc.code != "internal" and "\n" not in exc.message, name
        # messages that parse (an unknown label, a pointer without sectors) are refused by the session
