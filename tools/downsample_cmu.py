"""Make the bundled CMU clips in src/mimic/data/cmu/ from the 120 fps originals.

Usage::

    python tools/downsample_cmu.py [SOURCE_DIR] [DEST_DIR]

SOURCE_DIR defaults to ../shared/data/mocap/cmu (beside the repository),
DEST_DIR to src/mimic/data/cmu.  Every 4th frame is kept (120 -> 30 fps,
Frame Time 0.033333); the hierarchy is written back unchanged with mimic's
own BVH writer.  Also writes labels.csv (one style label per 142_* file,
covering the whole file).
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from mimic.formats.bvh import frame_time_for, read_bvh, write_bvh  # noqa: E402

FILES = ["142_02.bvh", "142_03.bvh", "142_08.bvh", "142_09.bvh", "142_11.bvh", "02_01.bvh", "05_06.bvh"]
LABELS = {"142_02.bvh": "clumsy", "142_03.bvh": "clumsy", "142_08.bvh": "happy", "142_09.bvh": "joy",
          "142_11.bvh": "marching"}
STRIDE = 4
FPS = 30.0


def main(argv: list[str]) -> int:
    src = Path(argv[1]) if len(argv) > 1 else ROOT.parent / "shared" / "data" / "mocap" / "cmu"
    dst = Path(argv[2]) if len(argv) > 2 else ROOT / "src" / "mimic" / "data" / "cmu"
    dst.mkdir(parents=True, exist_ok=True)
    ft = frame_time_for(FPS)
    durations = {}
    for name in FILES:
        skel, ch, file_ft = read_bvh(src / name)
        if abs(1.0 / file_ft - FPS * STRIDE) > 0.1:
            raise SystemExit(f"{name}: expected {FPS * STRIDE:g} fps, found {1.0 / file_ft:g}")
        out = ch[::STRIDE]
        write_bvh(dst / name, skel, out, ft)
        durations[name] = out.shape[0] * ft
        print(f"{name}: {ch.shape[0]} -> {out.shape[0]} frames")
    rows = ["file,start_s,end_s,label"]
    for name, label in LABELS.items():
        end = math.ceil(durations[name] * 10 + 1e-9) / 10 + 0.1
        rows.append(f"{name},0,{end:.1f},{label}")
    (dst / "labels.csv").write_text("\n".join(rows) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
