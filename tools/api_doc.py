"""Write docs/api.md, the API reference, from the docstrings of mimic's public objects.

    python tools/api_doc.py            # rewrite docs/api.md
    python tools/api_doc.py --check    # exit 1 if docs/api.md is not what the docstrings give

tests/test_docs.py runs the check, so the reference never drifts from the code.  Each entry is the
object's signature and the first paragraph of its docstring; the full docstrings (parameters,
shapes, returns) are one ``help()`` away.
"""
from __future__ import annotations

import argparse
import importlib
import inspect
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "api.md"

#: (section title, module, names): what a user of the library reaches for, in reading order.
SECTIONS = [
    ("The model", "mimic.model", ["MotionModel"]),
    ("Frames and timelines", "mimic.frames", ["FrameSet"]),
    ("", "mimic.timeline", ["Timeline"]),
    ("Errors", "mimic.errors", ["MimicError", "warn"]),
    ("Parameters", "mimic.params", ["validate", "defaults"]),
    ("Reading and writing files", "mimic.formats.registry", ["read_inputs", "adapter_for_path", "adapter_for_name",
                                                             "register"]),
    ("", "mimic.formats.base", ["FormatAdapter", "Source", "atomic_output"]),
    ("", "mimic.formats.gltf", ["write_gltf", "gltf_document"]),
    ("", "mimic.formats.mp4", ["write_mp4", "write_webm", "write_gif", "write_encoded"]),
    ("", "mimic.formats.video", ["compose_frames", "read_video_frames"]),
    ("Controller inputs", "mimic.inputs.steering", ["steering_labels", "turn_rate", "turn_classes", "speed_classes",
                                                    "turn_level"]),
    ("", "mimic.inputs.quantise", ["auto_labels", "flame_lean", "brightness_sector", "brightness_levels",
                                   "pointer_sector", "sector_title", "WaveGestureDetector"]),
    ("", "mimic.inputs.audio", ["read_with_audio", "audio_commands"]),
    ("Motion operations", "mimic.ops.skeleton", ["Skeleton", "forward_kinematics"]),
    ("", "mimic.ops.mirror", ["mirror_channels", "mirror_pairs"]),
    ("Model files", "mimic.modelfile", ["save", "load"]),
    ("Pipeline stages", "mimic.posespace", ["PoseSpace"]),
    ("", "mimic.density", ["PoseDensity"]),
    ("Planning", "mimic.planner", ["Planner"]),
    ("Scale-out on Dask", "mimic.distributed", ["connect", "close", "read_inputs", "DaskMapper"]),
    ("", "mimic.ops.parallel", ["LocalMapper", "RowBlocks"]),
    ("Evaluation and plots", "mimic.evaluation.evaluate", ["evaluate"]),
    ("", "mimic.evaluation.heading", ["heading_response"]),
    ("", "mimic.evaluation.plot", ["plot_model"]),
    ("The viewer", "mimic.viewer.server", ["serve", "ViewerServer", "create_app"]),
    ("", "mimic.viewer.testing", ["BackgroundServer"]),
]


def first_paragraph(obj) -> str:
    doc = inspect.getdoc(obj) or ""
    return " ".join(doc.split("\n\n")[0].split())


def signature(name: str, obj) -> str:
    """``name(a: int, b=2, *, c: str = 'x') -> T`` with annotations as written in the source."""
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return name
    ann = lambda a: a if isinstance(a, str) else getattr(a, "__name__", str(a))  # noqa: E731
    parts, star = [], False
    for prm in sig.parameters.values():
        if prm.name == "self":
            continue
        if prm.kind is prm.KEYWORD_ONLY and not star:
            parts.append("*")
            star = True
        text = {prm.VAR_POSITIONAL: "*", prm.VAR_KEYWORD: "**"}.get(prm.kind, "") + prm.name
        if prm.kind is prm.VAR_POSITIONAL:
            star = True
        if prm.annotation is not prm.empty:
            text += f": {ann(prm.annotation)}"
        if prm.default is not prm.empty:
            d = "<factory>" if "factory" in repr(prm.default) else repr(prm.default)
            text += f" = {d}" if prm.annotation is not prm.empty else f"={d}"
        parts.append(text)
    ret = "" if sig.return_annotation is sig.empty or sig.return_annotation in (None, "None") \
        else f" -> {ann(sig.return_annotation)}"
    return f"{name}({', '.join(parts)}){ret}"


def public_members(cls):
    for k, v in vars(cls).items():
        if k.startswith("_"):
            continue
        if isinstance(v, property):
            yield k, v, True
        elif callable(getattr(cls, k)) and not inspect.isclass(getattr(cls, k)):
            yield k, getattr(cls, k), False


def render() -> str:
    out = ["# API reference", "",
           "Generated from the docstrings by `python tools/api_doc.py` (tests/test_docs.py checks it is current).",
           "Each entry gives the signature and the docstring's first paragraph; `help(obj)` shows the rest.",
           "Command-line use is in the [README](../README.md); how the pieces fit, in [design.md](design.md).", ""]
    for title, modname, names in SECTIONS:
        mod = importlib.import_module(modname)
        if title:
            out += [f"## {title}", ""]
        for n in names:
            obj = getattr(mod, n)
            kind = "class" if inspect.isclass(obj) else "function"
            out += [f"### `{modname}.{n}`", "", f"{kind} `{signature(n, obj)}`", "", first_paragraph(obj), ""]
            if inspect.isclass(obj):
                rows = []
                for k, v, is_prop in public_members(obj):
                    sig = k if is_prop else signature(k, v)
                    rows.append(f"* `{sig}`{' (property)' if is_prop else ''}: {first_paragraph(v)}")
                if rows:
                    out += rows + [""]
    return "\n".join(out).rstrip() + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true")
    a = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT / "src"))
    text = render()
    if a.check:
        if not OUT.is_file() or OUT.read_text() != text:
            print("docs/api.md is out of date: run python tools/api_doc.py", file=sys.stderr)
            return 1
        return 0
    OUT.write_text(text)
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
