"""The ``mimic`` command line (typer).  Thin: parse, call the library, report.

Every user error is one line on stderr and exit code 2; Ctrl-C (or SIGTERM) is ``mimic:
interrupted`` and exit 130 (143).  Each command that writes files does so in one output
transaction (:func:`mimic.formats.base.output_transaction`): all of its outputs appear together,
or none does.  :func:`main` runs the typer app through click's own context API, so what an error
or an interrupt does is decided here, not by typer's or click's standalone handling.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import List, Optional

import typer

from .errors import Interrupted, MimicError, terminate_raises, warn
from .params import OPTIONS, PARAMS, check_option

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
            raise MimicError(f"--command must look like LABEL@SECONDS, got {c[:60]!r}")
        try:
            seconds = float(t)
        except ValueError:
            raise MimicError(f"--command {c[:60]!r}: {t[:20]!r} is not a number of seconds") from None
        out.append((check_option("command_time", seconds, cli=True), label))
    return out


def _option(name: str, default=None, **kw):
    """A command option whose help (and default, unless given) comes from :data:`mimic.params.OPTIONS`."""
    p = OPTIONS[name]
    return typer.Option(p.default if default is None else default, p.option, help=kw.pop("help", p.help), **kw)


def _transaction(*inputs):
    """The output transaction of a command that reads ``inputs``."""
    from .formats.base import output_transaction

    return output_transaction(inputs=[p for p in inputs if p is not None])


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
        pdf_tolerance: float = _param("pdf_tolerance"),
        lookahead: int = _param("lookahead"),
        seed: int = _param("seed"),
        labels: Optional[Path] = typer.Option(None, help="CSV file,start_s,end_s,label overriding file-stem labels."),
        velocity_weight: float = _param("velocity_weight"),
        blend: float = _param("blend_s"),
        audio: List[Path] = typer.Option([], "--audio", help="Sound file paired with each landmark input, in order: "
                                         "the listener model's audio classes (paper §IX-C)."),
        points: Optional[str] = typer.Option(None, help="Landmark points: contour44, all or a comma list of indices."),
        audio_classes: Optional[int] = typer.Option(None, help="Audio classes Ns (k-means over the MFCC frames) with "
                                                    f"--audio (default {OPTIONS['audio_classes'].default})."),
        size: Optional[str] = typer.Option(None, "--size", help="Video only: resize frames to WIDTHxHEIGHT (e.g. 185x140)."),
        auto_labels: Optional[str] = typer.Option(None, "--auto-labels", help="Label frames from the data: video by "
                                                  "lean, sector:N or brightness:N (mimic.inputs.quantise); BVH by "
                                                  "heading:N, speed:N or heading:N,speed:M (mimic.inputs.steering)."),
        mirror: bool = typer.Option(False, "--mirror", help="BVH only: also learn from every clip mirrored left-right "
                                    "(turns both ways; mimic.ops.mirror)."),
        reverse: bool = typer.Option(False, "--reverse", help="Video only: also learn from every clip played backwards "
                                     "(a time-lapse that opens can then close)."),
        dask: Optional[str] = typer.Option(None, "--dask", help="Fit on a Dask cluster: local, local:N (N worker "
                                           "processes) or a scheduler address (tcp://host:8786); the workers read "
                                           "the inputs from shared storage (docs/scale.md)."),
        reference_sources: bool = typer.Option(False, "--reference-sources", help="Video only: store the input "
                                               "files' paths and SHA-256 instead of the videos; loading needs them, "
                                               "unchanged (at the same path or beside the model)."),
        quiet: bool = typer.Option(False, "-q", "--quiet", help="Print nothing but errors.")):
    """Fit a motion model to recorded motion."""
    from .params import validate

    if output.suffix.lower() != ".npz":
        raise MimicError(f"{output}: model files end in .npz")
    if fps is not None:
        fps = check_option("fps", fps, cli=True)
    params = validate(dict(energy=energy, alpha=alpha, pdf_tolerance=pdf_tolerance, medoids=medoids, theta=theta,
                           lookahead=lookahead, seed=seed, velocity_weight=velocity_weight, blend_s=blend), cli=True)
    if audio_classes is not None:
        if not audio:
            raise MimicError("--audio-classes applies with --audio only (the audio classes of a face model)")
        audio_classes = check_option("audio_classes", audio_classes, cli=True)
    if dask is not None and audio:
        raise MimicError("--dask and --audio cannot be combined yet: fit face models on one machine")
    if dask is not None and (mirror or reverse):
        raise MimicError("--mirror and --reverse cannot be combined with --dask yet")
    if reference_sources:
        from .formats.registry import adapter_for_path

        other = next((p for p in inputs if adapter_for_path(p).name != "video"), None)
        if other is not None:
            raise MimicError(f"--reference-sources applies to video inputs only ({other} is not a video); "
                             "other models embed their small sources")
    with _transaction(*inputs, labels, *audio) as tx, _Progress(quiet) as prog:
        tx.reserve(output)
        client = None
        if dask is not None:
            from .distributed import connect

            client = connect(dask)
        try:
            model = _fit(inputs, fps, labels, audio, points, audio_classes, size, auto_labels, seed, params, client,
                         prog, mirror=mirror, reverse=reverse)
        finally:
            if client is not None:
                from .distributed import close

                close(client)
        model.save(output, reference_sources=reference_sources)
    if not quiet:
        print(_summary(model))
        print(f"model written to {output}")


def _fit(inputs, fps, labels, audio, points, audio_classes, size, auto_labels, seed, params, client, prog,
         mirror=False, reverse=False):
    """Read the inputs (on the cluster's workers with a client) and fit the model."""
    from .formats.registry import adapter_for_path, read_inputs
    from .model import MotionModel

    prog("reading inputs")
    vopts = _video_options(inputs, size, auto_labels, labels)
    if mirror:
        if any(adapter_for_path(p).name != "bvh" for p in inputs):
            raise MimicError("--mirror applies to BVH inputs only")
        vopts["mirror"] = True
    if reverse:
        if any(adapter_for_path(p).name != "video" for p in inputs):
            raise MimicError("--reverse applies to video inputs only")
        vopts["reverse"] = True
    if audio:
        from .inputs.audio import read_with_audio
        if labels is not None:
            raise MimicError("--labels and --audio both set the labels; give one of them")
        fs = read_with_audio(inputs, audio, fps=fps, points=points,
                             n_classes=audio_classes or OPTIONS["audio_classes"].default, seed=seed)
    else:
        if points is not None:
            if any(adapter_for_path(p).name != "landmarks" for p in inputs):
                raise MimicError("--points applies to landmark inputs only")
        opts = dict(fps=fps, labels_csv=labels, **({"points": points} if points else {}), **vopts)
        if client is not None:
            from .distributed import read_inputs as read_on_workers

            fs = read_on_workers(inputs, client, **opts)
        else:
            fs = read_inputs(inputs, **opts)
    return MotionModel(**params).fit(fs, progress=prog, client=client)


@app.command()
def synth(model_path: Path = typer.Argument(..., metavar="MODEL", help="Model file from 'mimic fit'."),
          output: Path = typer.Option(..., "-o", "--output", help="Output file (its suffix picks the format)."),
          seconds: Optional[float] = typer.Option(None, help="Length of the output in seconds (default with --audio: the audio's)."),
          max_seconds: Optional[float] = _option("max_seconds", None, help=OPTIONS["max_seconds"].help
                                                 + f" Default {OPTIONS['max_seconds'].default:g}."),
          audio: Optional[Path] = typer.Option(None, "--audio", help="Driving sound file for a face model fitted with --audio."),
          command: List[str] = typer.Option([], "--command", help="LABEL@SECONDS: request LABEL from that time on."),
          seed: int = _option("seed"),
          lookahead: Optional[int] = typer.Option(None, help="Trellis lookahead m (default: the model's)."),
          timeline: Optional[Path] = typer.Option(None, help="Also write the timeline as CSV."),
          frames: Optional[Path] = typer.Option(None, "--frames", help="Video only: also write every frame as PNG into this new folder."),
          loop: bool = typer.Option(False, "--loop", help="Video and face models: a seamless loop of about --seconds "
                                    "(the last frame leads to the first through a real transition)."),
          quiet: bool = typer.Option(False, "-q", "--quiet")):
    """Synthesize new motion from a model, optionally steered by commands."""
    from .formats.base import atomic_output
    from .model import MotionModel
    from .params import output_frames

    cmds = _parse_commands(command)
    seed = check_option("seed", seed, cli=True)
    if lookahead is not None:
        lookahead = check_option("lookahead", lookahead, cli=True)
    if max_seconds is not None:
        max_seconds = check_option("max_seconds", max_seconds, cli=True)
    if seconds is not None:
        seconds = check_option("seconds", seconds, cli=True)
    with _transaction(model_path, audio) as tx:
        tx.reserve(output, timeline, dirs=[frames])
        model = MotionModel.load(model_path)
        model.output_adapter(output)
        if frames is not None and model.format_ != "video":
            raise MimicError("--frames writes the PNG frames of a video model only")
        if loop and audio is not None:
            raise MimicError("--loop and --audio: a loop plays on its own, without a driving sound")
        if audio is not None:
            from .inputs.audio import audio_commands
            if cmds:
                raise MimicError("--command and --audio both steer the model; give one of them")
            audio_s, cmds = audio_commands(model, audio)
            length = audio_s if seconds is None else seconds
            output_frames(length, model.fps_, max_seconds, cli=True)
            tl = model.synthesize(length, cmds, seed=seed, lookahead=lookahead, strict=False, max_seconds=max_seconds)
            model.render(tl, output, audio=audio)
        else:
            if seconds is None:
                raise MimicError("give --seconds (or --audio to follow a driving sound file)")
            n = output_frames(seconds, model.fps_, max_seconds, cli=True)
            for t, label in cmds:
                if int(round(t * model.fps_)) >= n:
                    raise MimicError(f"--command {label}@{t:g} comes after the end of the output "
                                     f"(--seconds {seconds:g})")
            tl = model.synthesize(seconds, cmds, seed=seed, lookahead=lookahead, max_seconds=max_seconds,
                                  **({"loop": True} if loop else {}))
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
        print(f"alpha {i['alpha']}, PDF tolerance {i['pdf_tolerance']} nats, lookahead {i['lookahead']}, "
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
         out: Path = typer.Option(..., "--out", help="Folder for the figures (created if new; its parent must exist)."),
         timeline: Optional[Path] = typer.Option(None, help="A timeline CSV: adds the responsiveness histogram."),
         fmt: str = typer.Option("png", "--format", help="File format: png, svg or pdf."),
         dpi: Optional[int] = typer.Option(None, "--dpi", help="Resolution of PNG output, dots per inch "
                                           "(default: mimic.evaluation.plot.DPI).")):
    """Diagnostic plots: pose space, distance to medoids, transition matrix."""
    from .evaluation.plot import plot_model
    from .model import MotionModel
    from .timeline import Timeline

    with _transaction(model_path, timeline):
        m = MotionModel.load(model_path)
        tl = None
        if timeline is not None:
            tl = Timeline.from_csv(timeline, fps=m.fps_, label_names=m.label_names_, clip_names=m.clip_names_,
                                   clip_starts=m.clip_starts_, clip_stops=m.clip_stops_)
        written = plot_model(m, out, tl, fmt=fmt, **({"dpi": dpi} if dpi is not None else {}))
    for p in written:
        print(f"wrote {p}")


@app.command()
def serve(model_path: Path = typer.Argument(..., metavar="MODEL", help="Model file from 'mimic fit'."),
          host: str = typer.Option("127.0.0.1", help="Address to listen on (loopback unless --allow-remote)."),
          port: int = _option("port"),
          no_browser: bool = typer.Option(False, "--no-browser", help="Do not open the default browser."),
          allow_remote: bool = typer.Option(False, "--allow-remote", help="Permit a non-loopback --host."),
          max_sessions: int = _option("max_sessions"),
          seed: int = typer.Option(0, help="Seed of the first viewer session (later sessions count up).")):
    """Interactive viewer in the browser: steer the model live with keys, pointer, webcam or microphone."""
    from .model import MotionModel
    from .viewer.server import bind_socket, serve as run_viewer

    port = check_option("port", port, cli=True)
    max_sessions = check_option("max_sessions", max_sessions, cli=True)
    seed = check_option("seed", seed, cli=True)
    bind_socket(host, port, allow_remote).close()    # refuse a remote host before loading anything
    model = MotionModel.load(model_path)
    run_viewer(model, host=host, port=port, open_browser=not no_browser, allow_remote=allow_remote, seed=seed,
               max_sessions=max_sessions)


@app.command()
def demo(out: Optional[Path] = typer.Option(None, "--out", help="Write the synthesized BVH and timeline into this "
                                            "folder (created if new; its parent must exist) and exit."),
         seconds: float = typer.Option(40.0, help="Length of the demo motion."),
         seed: int = _option("seed"),
         port: int = _option("port", help="Viewer port (without --out)."),
         no_browser: bool = typer.Option(False, "--no-browser", help="Serve the viewer without opening a browser.")):
    """Style-switching walks from the bundled CMU motion capture: the browser viewer, or files with --out."""
    from .demo import demo_model
    from .formats.base import atomic_output, output_dir
    from .params import output_frames

    seed = check_option("seed", seed, cli=True)
    port = check_option("port", port, cli=True)
    output_frames(seconds, 30.0, cli=True)
    if out is not None and not out.parent.is_dir():
        raise MimicError(f"{out}: the folder {out.parent} does not exist")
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
    bvh, csv = out / "demo.bvh", out / "demo_timeline.csv"
    with _transaction():
        tl = model.synthesize(seconds, cmds, seed=seed)
        output_dir(out)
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


# --------------------------------------------------------------------------- running a command

def _click_error(exc: BaseException) -> tuple[int, str | None] | None:
    """(exit code, message) for the command-line parser's own exceptions, None for anything else.

    typer vendors click, so they are recognised by shape (``exit_code``), not by class.
    """
    code = getattr(exc, "exit_code", None)
    if not isinstance(code, int):
        return None
    if hasattr(exc, "format_message"):                      # a usage error: one line
        ctx = getattr(exc, "ctx", None)
        msg = " ".join(str(exc.format_message()).split())
        if type(exc).__name__ == "NoArgsIsHelpError":       # bare `mimic`: the help (rich has printed it already)
            text = str(exc.format_message()).strip()
            if text:
                print(text)
            return 2, None
        where = f" (see '{ctx.command_path} --help')" if ctx is not None else ""
        return 2, f"{msg[:300]}{where}"
    if type(exc).__name__ == "Abort":
        return 1, "aborted"
    return code, None                                       # Exit: --help printed, or a command's own exit


def _showwarning(message, category, filename, lineno, file=None, line=None) -> None:
    warn(f"{message}" if issubclass(category, UserWarning) and category is UserWarning
         else f"{category.__name__}: {message}")


def run(args: list[str] | None = None) -> int:
    """Run one ``mimic`` command line and return its exit status (0 ok, 2 bad input, 130 / 143 interrupted).

    Errors are one line on stderr; library warnings go through :func:`mimic.errors.warn`.
    """
    import warnings

    import typer.main

    args = sys.argv[1:] if args is None else [str(a) for a in args]
    with warnings.catch_warnings(), terminate_raises():
        warnings.simplefilter("default")
        warnings.showwarning = _showwarning
        try:
            cmd = typer.main.get_command(app)
            with cmd.make_context("mimic", list(args)) as ctx:
                cmd.invoke(ctx)
            return 0
        except MimicError as exc:
            _error(str(exc))
            return 2
        except KeyboardInterrupt as exc:
            signum = exc.signum if isinstance(exc, Interrupted) else 2
            print("mimic: interrupted", file=sys.stderr)
            return 128 + signum
        except OSError as exc:
            where = f"{exc.filename}: " if exc.filename else ""
            _error(f"{where}{exc.strerror or exc}")
            return 2
        except Exception as exc:
            parsed = _click_error(exc)
            if parsed is None:
                raise
            code, msg = parsed
            if msg is not None:
                _error(msg)
            return code


def _error(msg: str) -> None:
    print(f"mimic: error: {' '.join(msg.split())}", file=sys.stderr)


def main() -> None:
    """The ``mimic`` console script: :func:`run` on ``sys.argv``, exiting with its status unless that is 0."""
    code = run()
    if code:
        sys.exit(code)


if __name__ == "__main__":
    main()
