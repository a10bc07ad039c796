"""The bundled ReActIdle excerpts (tests/data/reactidle, MIT), unpacked once per test session."""
import atexit
import gzip
import shutil
import tempfile
from pathlib import Path

DATA = Path(__file__).resolve().parent / "data" / "reactidle"
_DIR: list[Path] = []


def reactidle_paths() -> tuple[Path, Path]:
    """``(genuine, acted)``: the two excerpts as plain BVH files (named like the originals)."""
    if not _DIR:
        d = Path(tempfile.mkdtemp(prefix="reactidle_"))
        atexit.register(shutil.rmtree, d, True)
        for gz in sorted(DATA.glob("*.excerpt.bvh.gz")):
            (d / gz.name.replace(".excerpt.bvh.gz", ".bvh")).write_bytes(gzip.decompress(gz.read_bytes()))
        _DIR.append(d)
    d = _DIR[0]
    return d / "idle_genuine_003_reactidle_mit.bvh", d / "idle_acted_003_reactidle_mit.bvh"
