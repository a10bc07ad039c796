"""The ``mimic`` command line (typer).  Thin: parse, call the library, report.

Every user error is one line on stderr and exit code 2.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import List, Optional

import typer

from .errors import MimicError
from .params import PARAMS

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="MIMiC: interactive example-based motion synthesis.")


def _console():
    from rich.console import Console
    return Console(stderr=True, highlight=False)


def _parse_commands(commands: list[str]) -> list[tuple[float, str]]:
    out = []
    for c in commands:
        label, sep, t = c.rpartition("@")
        if not sep or not label:
            raise MimicError(f"--command must look like LABEL@SECONDS, got {c!r}")
        try:
            out.append((float(t), label))
        except ValueError:
            raise MimicError(f"--command {c!r}: {t!r} is not a number of seconds") from None
    return out


def _video_options(inputs, size, auto_labels, labels) -> dict:
    """--size (video) and --auto-labels (video, BVH) as read options; an error with other inputs."""
    opts = {k: v for k, v in (("size", size), ("auto_labels", auto_labels)) if v is not None}
    if opts:
        from .formats.registry import adapter_for_path
        kinds = {adapter_for_path(p).name for p in inputs}
        if size is not None and kinds != {"video"}:
            raise MimicError("--size applies to video inputs only")
        if auto_labels is not None and not kinds <= {"video", "bvh"}:
            raise MimicError("--auto-labels applies to video and BVH inputs only")
        if auto_labels is not None and labels is not None:
            raise MimicError("--labels and --auto-labels both set the labels; give one of them")
    return opts


class _Progress:
    """Stage messages with elapsed time, on stderr; a spinner on a terminal."""

    def __init__(self, quiet: bool = False):
        self.console = _console()
        self.quiet = quiet
        self.t0 = time.perf_counter()
        self.status = None

    def __enter__(self):
        if not self.quiet and self.console.is_terminal:
            self.status = self.console.status("starting")
            self.status.__enter__()
        return self

    def __call__(self, msg: str) -> None:
        if self.status is not None:
            self.status.update(f"{msg} [{time.perf_counter() - self.t0:.1f} s]")

    def __exit__(self, *exc):
        if self.status is not None:
            self.status.__exit__(*exc)


def _summary(model) -> str:
    i = model.info()
    labels = ", ".join(f"{k} ({v})" for k, v in i["labels"].items())
    auto = lambda flag: " (auto)" if flag else ""  # noqa: E731
    return (f"frames {i['frames']} at {i['fps']:g} fps in {len(i['clips'])} clip(s); "
            f"dims kept {i['dims_kept']} of {i['features']} ({i['energy']:.0%} energy)\n"
            f"medoids {i['medoids']}{auto(i['medoids_auto'])}, clusters {i['clusters']}, "
            f"theta {i['theta']:.4g}{auto(i['theta_auto'])} (= {i['theta_abs']:.4g} in pose-space units), "
            f"cut points {i['cut_points']}, subsequences {i['subsequences']} "
            f"(mean {i['mean_subsequence_s']:.2f} s)\nlabels: {labels}\n"
            "longest wait for a label along the shortest route: "
            + ", ".join(f"{k} {v:.1f} s" if v is not None else f"{k} not from everywhere"
                        for k, v in i["worst_wait_s"].items()))


def _param(name: str):
    """A ``mimic fit`` option whose default and help come from the parameter table."""
    p = PARAMS[name]
    return typer.Option(p.default, p.option, help=p.help)


@app.command()
def fit(inputs: List[Path] = typer.Argument(..., help="Input files (BVH, C3D ...); one clip each."),
        output: Path = typer.Option(..., "-o", "--output", help="Model file to write (.npz)."),
        fps: Optional[float] = typer.Option(None, help="Resample inputs to this frame rate."),
        medoids: str = _param("medoids"),
        theta: str = _param("theta"),
        alpha: float = _param("alpha"),
        energy: float = _param("energy"),
        neighbours: int = _param("neighbours"),
        lookahead: int = _param("lookahead"),
        seed: int = _param("seed"),
        labels: Optional[Path] = typer.Option(None, help="CSV file,start_s,end_s,label overriding file-stem labels."),
        velocity_weight: float = _param("velocity_weight"),
        blend: float = _param("blend_s"),
        audio: List[Path] = typer.Option([], "--audio", help="Sound file paired with each landmark input, in order: "
                                         "the listener model's audio classes (paper §IX-C)."),
        points: Optional[str] = typer.Option(None, help="Landmark points: contour44, all or a comma list of indices."),
        audio_classes: int = typer.Option(25, help="Audio classes Ns (k-means over the MFCC frames) with --audio."),
        size: Optional[str] = typer.Option(None, "--size", help="Video only: resize frames to WIDTHxHEIGHT (e.g. 185x140)."),
        auto_labels: Optional[str] = typer.Option(None, "--auto-labels", help="Label frames from the data: video by "
                                                  "lean, sector:N or brightness:N (mimic.inputs.quantise); BVH by "
                                                  "heading:N, speed:N or heading:N,speed:M (mimic.inputs.steering)."),
        mirror: bool = typer.Option(False, "--mirror", help="BVH only: also learn from every clip mirrored left-right "
                                    "(turns both ways; mimic.ops.mirror)."),
        reverse: bool = typer.Option(False, "--reverse", help="Video only: also learn from every clip played backwards "
                                     "(a time-lapse that opens can then close)."),
        quiet: bool = typer.Option(False, "-q", "--quiet", help="Print nothing but errors.")):
    """Fit a motion model to recorded motion."""
    from .formats.registry import read_inputs
    from .model import MotionModel
    from .params import validate

    if output.suffix.lower() != ".npz":
        raise MimicError(f"{output}: model files end in .npz")
    if fps is not None and not (fps > 0):
        raise MimicError(f"--fps must be positive, got {fps}")
    params = validate(dict(energy=energy, alpha=alpha, neighbours=neighbours, medoids=medoids, theta=theta,
                           lookahead=lookahead, seed=seed, velocity_weight=velocity_weight, blend_s=blend), cli=True)
    with _Progress(quiet) as prog:
        prog("reading inputs")
        vopts = _video_options(inputs, size, auto_labels, labels)
        if mirror:
            from .formats.registry import adapter_for_path
            if any(adapter_for_path(p).name != "bvh" for p in inputs):
                raise MimicError("--mirror applies to BVH inputs only")
            vopts["mirror"] = True
        if reverse:
            from .formats.registry import adapter_for_path
            if any(adapter_for_path(p).name != "video" for p in inputs):
                raise MimicError("--reverse applies to video inputs only")
            vopts["reverse"] = True
        if audio:
            from .inputs.audio import read_with_audio
            if labels is not None:
                raise MimicError("--labels and --audio both set the labels; give one of them")
            fs = read_with_audio(inputs, audio, fps=fps, points=points, n_classes=audio_classes, seed=seed)
        else:
            if points is not None:
                from .formats.registry import adapter_for_path
                if any(adapter_for_path(p).name != "landmarks" for p in inputs):
                    raise MimicError("--points applies to landmark inputs only")
            fs = read_inputs(inputs, fps=fps, labels_csv=labels, **({"points": points} if points else {}), **vopts)
        model = MotionModel(**params).fit(fs, progress=prog)
        model.save(output)
    if not quiet:
        print(_summary(model))
        print(f"model written to {output}")


@app.command()
def synth(model_path: Path = typer.Argument(..., metavar="MODEL", help="Model file from 'mimic fit'."),
          output: Path = typer.Option(..., "-o", "--output", help="Output file (its suffix picks the format)."),
          seconds: Optional[float] = typer.Option(None, help="Length of the output in seconds (default with --audio: the audio's)."),
          audio: Optional[Path] = typer.Option(None, "--audio", help="Driving sound file for a face model fitted with --audio."),
          command: List[str] = typer.Option([], "--command", help="LABEL@SECONDS: request LABEL from that time on."),
          seed: int = typer.Option(0, help="Random seed."),
          lookahead: Optional[int] = typer.Option(None, help="Trellis lookahead m (default: the model's)."),
          timeline: Optional[Path] = typer.Option(None, help="Also write the timeline as CSV."),
          frames: Optional[Path] = typer.Option(None, "--frames", help="Video only: also write every frame as PNG into this new folder."),
          loop: bool = typer.Option(False, "--loop", help="Video and face models: a seamless loop of about --seconds "
                                    "(the last frame leads to the first through a real transition)."),
          quiet: bool = typer.Option(False, "-q", "--quiet")):
    """Synthesize new motion from a model, optionally steered by commands."""
    from .formats.base import atomic_output
    from .model import MotionModel

    cmds = _parse_commands(command)
    if lookahead is not None:
        PARAMS["lookahead"].check(lookahead, "--lookahead")
    model = MotionModel.load(model_path)
    if frames is not None and model.format_ != "video":
        raise MimicError("--frames writes the PNG frames of a video model only")
    if loop and audio is not None:
        raise MimicError("--loop and --audio: a loop plays on its own, without a driving sound")
    if audio is not None:
        from .inputs.audio import audio_commands
        if cmds:
            raise MimicError("--command and --audio both steer the model; give one of them")
        audio_s, cmds = audio_commands(model, audio)
        tl = model.synthesize(audio_s if seconds is None else seconds, cmds, seed=seed, lookahead=lookahead,
                              strict=False)
        model.render(tl, output, audio=audio)
    else:
        if seconds is None:
            raise MimicError("give --seconds (or --audio to follow a driving sound file)")
        tl = model.synthesize(seconds, cmds, seed=seed, lookahead=lookahead, **({"loop": True} if loop else {}))
        model.render(tl, output, **({"frames_dir": frames} if frames is not None else {}))
    if timeline is not None:
        with atomic_output(timeline) as tmp:
            tmp.write_text(tl.to_csv())
    if not quiet:
        print(f"{len(tl)} frames ({len(tl) / tl.fps:.2f} s) with {len(tl.transitions())} blended transitions "
              f"written to {output}" + (f"; timeline in {timeline}" if timeline else ""))


@app.command()
def info(model_path: Path = typer.Argument(..., metavar="MODEL"),
         as_json: bool = typer.Option(False, "--json", help="Print JSON.")):
    """Print a fitted model's parameters and statistics."""
    from .model import MotionModel

    m = MotionModel.load(model_path)
    if as_json:
        print(json.dumps(m.info(), indent=2))
    else:
        print(_summary(m))
        i = m.info()
        print(f"alpha {i['alpha']}, neighbours {i['neighbours']}, lookahead {i['lookahead']}, "
              f"velocity weight {i['velocity_weight']}, blend {i['blend_frames']} frames, seed {i['seed']}")
        print(f"k-medoids: {i['segmentation']['k_medoids']}; merged medoids {i['segmentation']['merged_medoids']}, "
              f"pruned clusters {i['segmentation']['pruned_clusters']}")


@app.command()
def evaluate(model_path: Path = typer.Argument(..., metavar="MODEL", help="Model file from 'mimic fit'."),
             output: Path = typer.Argument(..., metavar="SYNTH_OUTPUT", help="A file written by 'mimic synth'."),
             timeline: Optional[Path] = typer.Option(None, help="The timeline CSV from 'mimic synth --timeline'."),
             as_json: bool = typer.Option(False, "--json", help="Print JSON.")):
    """Objective quality, novelty and responsiveness of synthesized output."""
    from .evaluation.evaluate import evaluate as run_evaluate
    from .evaluation.report import print_report
    from .model import MotionModel

    rep = run_evaluate(MotionModel.load(model_path), output, timeline)
    if as_json:
        print(json.dumps(rep, indent=2))
    else:
        print_report(rep)


@app.command()
def plot(model_path: Path = typer.Argument(..., metavar="MODEL", help="Model file from 'mimic fit'."),
         out: Path = typer.Option(..., "--out", help="Directory for the figures."),
         timeline: Optional[Path] = typer.Option(None, help="A timeline CSV: adds the responsiveness histogram."),
         fmt: str = typer.Option("png", "--format", help="File format: png, svg or pdf."),
         dpi: Optional[int] = typer.Option(None, "--dpi", help="Resolution of PNG output, dots per inch "
                                           "(default: mimic.evaluation.plot.DPI).")):
    """Diagnostic plots: pose space, distance to medoids, transition matrix."""
    from .evaluation.plot import plot_model
    from .model import MotionModel
    from .timeline import Timeline

    m = MotionModel.load(model_path)
    tl = None
    if timeline is not None:
        tl = Timeline.from_csv(timeline, fps=m.fps_, label_names=m.label_names_, clip_names=m.clip_names_,
                               clip_starts=m.clip_starts_, clip_stops=m.clip_stops_)
    for p in plot_model(m, out, tl, fmt=fmt, **({"dpi": dpi} if dpi is not None else {})):
        print(f"wrote {p}")


@app.command()
def serve(model_path: Path = typer.Argument(..., metavar="MODEL", help="Model file from 'mimic fit'."),
          host: str = typer.Option("127.0.0.1", help="Address to listen on (loopback unless --allow-remote)."),
          port: int = typer.Option(8765, help="Port to listen on (0: any free port)."),
          no_browser: bool = typer.Option(False, "--no-browser", help="Do not open the default browser."),
          allow_remote: bool = typer.Option(False, "--allow-remote", help="Permit a non-loopback --host."),
          seed: int = typer.Option(0, help="Seed of the first viewer session (later sessions count up).")):
    """Interactive viewer in the browser: steer the model live with keys, pointer, webcam or microphone."""
    from .model import MotionModel
    from .viewer.server import bind_socket, serve as run_viewer

    bind_socket(host, port, allow_remote).close()    # refuse a remote host before loading anything
    model = MotionModel.load(model_path)
    run_viewer(model, host=host, port=port, open_browser=not no_browser, allow_remote=allow_remote, seed=seed)


@app.command()
def demo(out: Optional[Path] = typer.Option(None, "--out", help="Write the synthesized BVH and timeline here and exit."),
         seconds: float = typer.Option(40.0, help="Length of the demo motion."),
         seed: int = typer.Option(0, help="Random seed."),
         port: int = typer.Option(8765, help="Viewer port (without --out)."),
         no_browser: bool = typer.Option(False, "--no-browser", help="Serve the viewer without opening a browser.")):
    """Style-switching walks from the bundled CMU motion capture: the browser viewer, or files with --out."""
    from .demo import demo_model
    from .formats.base import atomic_output

    with _Progress() as prog:
        model, cached, hit = demo_model(prog)
    print(("loaded cached model " if hit else "fitted the bundled CMU walks; cached at ") + str(cached))
    print(_summary(model))
    if out is None:
        from .viewer.server import serve as run_viewer

        run_viewer(model, host="127.0.0.1", port=port, open_browser=not no_browser, seed=seed)
        return
    styles = [n for n in model.label_names_]
    step = seconds / (len(styles) + 1)
    cmds = [(round(step * (i + 1), 2), s) for i, s in enumerate(styles[1:] + styles[:1])]
    tl = model.synthesize(seconds, cmds, seed=seed)
    bvh, csv = out / "demo.bvh", out / "demo_timeline.csv"
    model.render(tl, bvh)
    with atomic_output(csv) as tmp:
        tmp.write_text(tl.to_csv())
    fr = tl.frame_index()
    print("commands: " + ", ".join(f"{s}@{t:g}s" for t, s in cmds))
    for t, s in cmds:
        f0 = int(round(t * tl.fps))
        hit = [i for i in range(f0, len(tl)) if tl.label[i] == model.label_names_.index(s)]
        print(f"  {s:>10s} requested at {t:6.2f} s -> " + (f"reached after {(hit[0] - f0) / tl.fps:.2f} s" if hit else "not reached"))
    print(f"wrote {bvh} ({len(tl)} frames, {len(tl.transitions())} transitions, "
          f"{len(set(fr.tolist()))} distinct source frames) and {csv}")


def main() -> None:
    try:
        app(standalone_mode=False)
    except MimicError as exc:
        print(f"mimic: error: {exc}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        print("mimic: interrupted", file=sys.stderr)
        sys.exit(130)
    except OSError as exc:
        print(f"mimic: error: {exc.filename or ''}{': ' if exc.filename else ''}{exc.strerror or exc}", file=sys.stderr)
        sys.exit(2)
    except Exception as exc:
        # the command-line parser's own errors (typer may vendor click, so match by shape, not class)
        if hasattr(exc, "exit_code") and hasattr(exc, "format_message"):
            if type(exc).__name__ == "Abort":
                sys.exit(1)
            ctx = getattr(exc, "ctx", None)
            where = f" (see '{ctx.command_path} --help')" if ctx is not None else ""
            print(f"mimic: error: {exc.format_message()}{where}", file=sys.stderr)
            sys.exit(2 if exc.exit_code not in (0, 1) else exc.exit_code)
        raise


if __name__ == "__main__":
    main()
