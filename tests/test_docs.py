"""The docs stay true to the code: the API reference is generated from the docstrings and current, every
public object has a docstring, and the figures docs/video.md quotes for the bundled video are what fit gives."""
import importlib
import inspect
import pkgutil
import re
import sys
from pathlib import Path

import pytest

import mimic

ROOT = Path(__file__).resolve().parents[1]


def public_objects():
    """(qualified name, object) of every class, function, method and property a module exports in __all__."""
    for m in pkgutil.walk_packages(mimic.__path__, "mimic."):
        if m.name.endswith("__main__"):
            continue
        mod = importlib.import_module(m.name)
        for n in getattr(mod, "__all__", []):
            obj = getattr(mod, n, None)
            if obj is None or getattr(obj, "__module__", mod.__name__) != mod.__name__:
                continue
            if not (inspect.isclass(obj) or inspect.isfunction(obj)):
                continue
            yield f"{mod.__name__}.{n}", obj
            if inspect.isclass(obj):
                for k, v in vars(obj).items():
                    if k.startswith("_"):
                        continue
                    if isinstance(v, property):
                        yield f"{mod.__name__}.{n}.{k}", v
                    elif callable(getattr(obj, k)) and not inspect.isclass(getattr(obj, k)):
                        yield f"{mod.__name__}.{n}.{k}", getattr(obj, k)


def test_every_public_object_has_a_docstring():
    missing = [name for name, obj in public_objects()
               if not ((obj.__doc__ or "").strip() if isinstance(obj, property) else inspect.getdoc(obj))]
    assert missing == []


def test_api_reference_is_generated_and_current():
    sys.path.insert(0, str(ROOT / "tools"))
    try:
        import api_doc
    finally:
        sys.path.pop(0)
    assert (ROOT / "docs" / "api.md").read_text() == api_doc.render(), "run python tools/api_doc.py"
    for _, modname, names in api_doc.SECTIONS:        # every listed name exists (render would fail otherwise)
        mod = importlib.import_module(modname)
        assert all(hasattr(mod, n) for n in names)


def test_docs_links_point_at_files_that_exist():
    for md in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for target in re.findall(r"\]\(([^)#:\s]+)(?:#[^)]*)?\)", md.read_text()):
            assert (md.parent / target).exists(), f"{md.name}: broken link {target}"


@pytest.mark.slow
def test_video_md_figures_for_the_bundled_fire_are_what_fit_gives(cli, tmp_path):
    """docs/video.md: the fire front at 128x122 with --energy 0.8 --theta 0.7 gives the clusters and
    cut points its table states."""
    import json

    text = (ROOT / "docs" / "video.md").read_text()
    m = re.search(r"\| fire_front \(bundled, 720 frames\) \| 128×122 \| `--energy 0\.8 --theta 0\.7` \| "
                  r"(\d+) clusters, (\d+) cut points \|", text)
    assert m, "the fire row of docs/video.md's table"
    video = ROOT / "src" / "mimic" / "data" / "video" / "fire_front.mp4"
    r = cli("fit", video, "-o", tmp_path / "f.npz", "--size", "128x122", "--energy", "0.8", "--theta", "0.7", "-q")
    assert r.returncode == 0, r.stderr
    info = json.loads(cli("info", tmp_path / "f.npz", "--json").stdout)
    assert (info["clusters"], info["cut_points"]) == (int(m.group(1)), int(m.group(2)))
