"""The ``mimic`` command line (typer).  Thin: parse, call the library, report.

Every user error is one line on stderr and exit code 2; Ctrl-C (or SIGTERM) is ``mimic:
interrupted`` and exit 130 (143).  Each command that writes files does so in one output
transaction (:func:`mimic.formats.base.output_transaction`): all of its outputs appear together,
or none does.  :func:`run` runs the typer app through click's own context API, so what an error
or an interrupt does is decided here, not by typer's or click's standalone handling.

What every command shares:

* ``-q`` shows nothing but warnings and errors (no progress, no report; ``--json`` still prints
  its JSON); ``-v`` adds the time of every stage on stderr, plus what each command's ``-v``
  help says (fit and info: the Nc/θ search; synth: every command's reach time; demo: the model's
  summary; serve: the server's request log).
* Progress goes to stderr (:class:`_Report`): a rich bar with the stage, its fraction, elapsed
  time and ETA on a terminal; plain lines (``mimic: 12.4 s, <stage>: 3/5 (60%), ~8 s left``)
  every :data:`LINE_PERIOD_S` seconds when stderr is a file or a pipe, whether or not the stage
  counts its work.  ``MIMIC_PROGRESS=auto|bar|lines|off`` overrides the choice.  The library
  reports through plain callables (``progress(stage, done=None, total=None)``); only this module
  renders them.
* The help is written here from the click command objects (:func:`_write_help`), the same on
  every terminal: ``Usage: mimic fit [OPTIONS] INPUT...``, ``-o, --output PATH``, flags without
  a type, defaults shown.
* ``mimic fit`` has one option per :data:`mimic.params.PARAMS` field, generated from the table
  (:func:`_with_fit_params`), and ``--config FILE.toml`` with the same names as keys; options on
  the command line override the file.
"""
from __future__ import annotations

import inspect
import json
import os
import sys
import threading
import time
from pathlib import Path
from typing import List, Optional

import typer
import typer.core

from .errors import Interrupted, MimicError, terminate_raises, warn
from .params import OPTIONS, PARAMS, Param, check_option

#: Where progress goes, from the environment variable ``MIMIC_PROGRESS``: ``auto`` (a bar on a terminal,
#: plain lines otherwise), ``bar``, ``lines`` or ``off``.
PROGRESS_MODES = ("auto", "bar", "lines", "off")
#: Seconds between plain progress lines (stderr not a terminal).
LINE_PERIOD_S = 2.0
#: Seconds between two looks of the heartbeat thread at the clock.
BEAT_S = 0.1
#: Width of the help text (fixed, so the help reads the same everywhere).
HELP_WIDTH = 80
#: Largest ``--config`` file read (bytes).
CONFIG_MAX_BYTES = 1 << 20
#: Environment variables the help lists.
ENVIRONMENT = (("MIMIC_PROGRESS", "auto (default: a bar on a terminal, plain lines otherwise), bar, lines or off."),
               ("MIMIC_CACHE", "Folder of the demo's fitted model (default ~/.cache/mimic)."))


# --------------------------------------------------------------------------- help

def _metavar(p) -> str:
    return p.metavar or p.name.upper()


def _arg_usage(p) -> str:
    name = _metavar(p) + ("..." if p.nargs == -1 else "")
    return name if p.required else f"[{name}]"


def _opt_name(p) -> str:
    names = ", ".join(p.opts) + "".join(f" / {o}" for o in p.secondary_opts)     # --mirror / --no-mirror
    return names if p.is_flag else f"{names} {_metavar(p)}"


def _default_text(p) -> str | None:
    """The default an option's help shows (None: no default worth showing)."""
    if p.is_flag or p.required or p.show_default is False:
        return None
    if isinstance(p.show_default, str):
        return p.show_default or None
    v = p.default
    if v is None or callable(v) or (isinstance(v, (list, tuple)) and not v):
        return None
    return f"{v:g}" if isinstance(v, float) else str(v)


def _opt_help(p) -> str:
    text = " ".join((p.help or "").split())
    extra = [f"default: {d}" for d in [_default_text(p)] if d is not None]
    if getattr(p, "multiple", False):
        extra.append("repeatable")
    if p.required:
        extra.append("required")
    return text + (f"  [{'; '.join(extra)}]" if extra else "")


def _write_help(cmd, ctx, f) -> None:
    """A command's (or the app's) help from its click objects: usage, text, arguments, options."""
    params = [p for p in cmd.get_params(ctx) if not getattr(p, "hidden", False)]
    args = [p for p in params if p.param_type_name == "argument"]
    opts = [p for p in params if p.param_type_name == "option"]
    group = hasattr(cmd, "list_commands")
    f.write_usage(ctx.command_path, " ".join(["[OPTIONS]"] + [_arg_usage(a) for a in args]
                                             + (["COMMAND [ARGS]..."] if group else [])))
    if cmd.help:
        f.write_paragraph()
        with f.indentation():
            f.write_text(inspect.cleandoc(cmd.help))
    if args:
        with f.section("Arguments"):
            f.write_dl([(_metavar(a) + ("..." if a.nargs == -1 else ""), " ".join((a.help or "").split()))
                        for a in args])
    fit_params = [p for p in opts if ctx.info_name == "fit" and p.name in PARAMS]
    with f.section("Options"):
        f.write_dl([(_opt_name(p), _opt_help(p)) for p in opts if p not in fit_params])
    if fit_params:
        with f.section("Fit parameters (mimic.params.PARAMS; also keys of --config)"):
            f.write_dl([(_opt_name(p), _opt_help(p)) for p in fit_params])
    if group:
        with f.section("Commands"):
            f.write_dl([(name, inspect.cleandoc(c.help or "").split("\n")[0])
                        for name in cmd.list_commands(ctx) for c in [cmd.get_command(ctx, name)]])
        with f.section("Environment"):
            f.write_dl(list(ENVIRONMENT))
        f.write_paragraph()
        f.write_text("Run 'mimic COMMAND --help' for the arguments and options of a command.")


class _Help:
    """The help of :func:`_write_help` instead of typer's (which shows ``<bool>``, ``{inputs}`` ...)."""

    def format_help(self, ctx, formatter) -> None:
        _write_help(self, ctx, formatter)


class _Command(_Help, typer.core.TyperCommand):
    """A mimic command (typer's, with mimic's help)."""


class _Group(_Help, typer.core.TyperGroup):
    """The mimic app (typer's, with mimic's help)."""


app = typer.Typer(cls=_Group, add_completion=False, pretty_exceptions_enable=False, rich_markup_mode=None)


def _version(value: bool) -> None:
    if value:
        from . import __version__

        print(f"mimic {__version__}")
        raise typer.Exit()


@app.callback()
def _main(version: bool = typer.Option(False, "--version", is_eager=True, callback=_version,
                                       help="Print the version and exit.")) -> None:
    """MIMiC: interactive example-based motion synthesis (Okwechime, Ong & Bowden, IEEE TMM 2011)."""


def _command(fn):
    """Register ``fn`` as a command of the app, with mimic's help."""
    return app.command(cls=_Command)(fn)


def _quiet():
    return typer.Option(False, "-q", "--quiet", help="Print nothing but warnings and errors: no progress, no report.")


def _verbose(adds: str = ""):
    return typer.Option(False, "-v", "--verbose", help="Also print the time each stage took" + (f", and {adds}"
                                                                                                 if adds else "") + ".")


def _json_flag(what: str):
    return typer.Option(False, "--json", help=f"Print {what} as one JSON object on stdout (no other text there).")


# --------------------------------------------------------------------------- progress

def _progress_mode() -> str:
    mode = os.environ.get("MIMIC_PROGRESS", "auto").strip().lower() or "auto"
    if mode not in PROGRESS_MODES:
        raise MimicError(f"MIMIC_PROGRESS must be {', '.join(PROGRESS_MODES[:-1])} or {PROGRESS_MODES[-1]}, "
                         f"got {mode[:20]!r}")
    if mode == "auto":
        isatty = getattr(sys.stderr, "isatty", None)
        return "bar" if isatty is not None and isatty() else "lines"
    return mode


def _duration(s: float) -> str:
    return "<1 s" if s < 1 else f"{s:.0f} s" if s < 120 else f"{s / 60:.1f} min"


class _Report:
    """What a command shows of its work on stderr, and the time of each stage.

    It is the library's progress callable: ``report(stage)`` starts a stage, ``report(stage, done,
    total)`` says how far it is (a new stage name starts a new stage).  On a terminal a rich bar
    shows the stage, its fraction, elapsed time and ETA; elsewhere a heartbeat thread prints a plain
    line every :data:`LINE_PERIOD_S` seconds, ticks or not (a long task that does not count still
    shows it is alive), and ``mimic: N s, done`` at the end if it printed any.  ``quiet``: nothing.
    ``verbose``: a line per finished stage with its time.
    """

    def __init__(self, quiet: bool = False, verbose: bool = False):
        self.mode = "off" if quiet else _progress_mode()
        self.verbose = verbose and not quiet
        self.t0 = time.perf_counter()
        self.stage: str | None = None
        self.stage_t0 = self.t0
        self.done: int | None = None
        self.total: int | None = None
        #: ``{"stage": name, "seconds": time}`` of every finished stage, in order
        self.timings: list[dict] = []
        self._lock = threading.Lock()
        self._last = self.t0
        self._lines = 0
        self._stop = threading.Event()
        self._thread = None
        self._bar = None

    @property
    def elapsed(self) -> float:
        """Seconds since the command started."""
        return time.perf_counter() - self.t0

    def __enter__(self) -> "_Report":
        if self.mode == "bar":
            from rich.console import Console
            from rich.progress import (BarColumn, Progress, ProgressColumn, SpinnerColumn, TaskProgressColumn,
                                       TextColumn, TimeElapsedColumn, TimeRemainingColumn)
            from rich.text import Text

            t0 = self.t0

            class InAll(ProgressColumn):
                def render(self, task):
                    return Text(f"{_duration(time.perf_counter() - t0)} in all", style="progress.elapsed")

            con = Console(file=sys.stderr, force_terminal=True, highlight=False)
            self._bar = Progress(SpinnerColumn(), TextColumn("{task.description}"), BarColumn(), TaskProgressColumn(),
                                 TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(), InAll(), console=con,
                                 transient=True, redirect_stdout=False)
            self._bar.start()
            self._task = self._bar.add_task("starting", total=None)
        elif self.mode == "lines":
            self._thread = threading.Thread(target=self._beat, name="mimic-progress", daemon=True)
            self._thread.start()
        return self

    def __call__(self, stage: str, done: int | None = None, total: int | None = None) -> None:
        now = time.perf_counter()
        with self._lock:
            if stage != self.stage:
                self._end_stage(now)
                self.stage, self.stage_t0 = stage, now
                if self._bar is not None:       # a task per stage: its own elapsed time, no stale total
                    self._bar.remove_task(self._task)
                    self._task = self._bar.add_task(stage, total=total, completed=done or 0)
            elif self._bar is not None:
                self._bar.update(self._task, total=total, completed=done or 0)
            self.done, self.total = done, total

    def __exit__(self, exc_type, *exc) -> None:
        with self._lock:
            if exc_type is None:
                self._end_stage(time.perf_counter())
            self.stage = None
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        if self._bar is not None:
            self._bar.stop()
        if exc_type is None and (self._lines or self.verbose):
            self._write(f"mimic: {self.elapsed:.1f} s, done")

    def _end_stage(self, now: float) -> None:
        if self.stage is None:
            return
        dt = now - self.stage_t0
        self.timings.append({"stage": self.stage, "seconds": round(dt, 3)})
        if self.verbose:
            self._write(f"mimic: {self.stage}: {dt:.2f} s")

    def _write(self, line: str) -> None:
        if self._bar is not None and self._bar.live.is_started:
            self._bar.console.print(line, markup=False)
        else:
            print(line, file=sys.stderr, flush=True)

    def _line(self, now: float) -> str:
        text = f"mimic: {now - self.t0:.1f} s, {self.stage or 'starting'}"
        done, total = self.done, self.total
        if total:
            text += f": {done or 0}/{total} ({(done or 0) / total:.0%})"
            if done and done < total:
                left = _duration((now - self.stage_t0) * (total - done) / done)
                text += f", {left if left.startswith('<') else '~' + left} left"
        elif done:                              # a stage of several passes: how many there are is not known
            text += f": {done} tasks done"
        return text

    def _beat(self) -> None:
        while not self._stop.wait(BEAT_S):
            with self._lock:
                now = time.perf_counter()
                if now - self._last >= LINE_PERIOD_S:
                    self._write(self._line(now))
                    self._last = now
                    self._lines += 1


# --------------------------------------------------------------------------- shared helpers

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
        # the shared check, naming the time after @ rather than the whole option
        out.append((OPTIONS["command_time"].check(seconds, f"--command {c[:60]!r}: the time after @"), label))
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


def _search_shortfall(i: dict) -> str | None:
    """What the graph an automatic Nc / θ search kept misses of its criteria (None: nothing, or both given)."""
    seg = i.get("segmentation", {})
    if not (seg.get("unmet") and (seg.get("auto_medoids") or seg.get("auto_theta"))):
        return None
    return ("no Nc / theta tried meets every criterion of the automatic search; the graph kept has "
            + "; ".join(seg["unmet"]) + f"; mean subsequence {i['mean_subsequence_s']:.2f} s "
            "(mimic fit -v lists every Nc tried)")


def _summary(model, shortfall: bool = True) -> str:
    """The model in a few lines (``shortfall``: with the search's shortfall, which fit warns of instead)."""
    i = model.info()
    short = _search_shortfall(i) if shortfall else None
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
                        for k, v in i["worst_wait_s"].items())
            + (f"\n{short}" if short else "")
            + "".join(f"\nlabel {k}: {v['why']} (best wait "
                      + (f"{v['best_wait_s']:.1f} s, from {v['reachable_from']:.0%} of subsequences)"
                         if v["best_wait_s"] is not None else "none)")
                      for k, v in i.get("unreachable_labels", {}).items())
            + "".join(f"\n{k.replace('_', ' ')}: {', '.join(map(str, v)) if isinstance(v, list) else v}"
                      for k, v in i.get("source", {}).items() if v not in ([], None)))


def _search_table(model) -> str:
    """The Nc / θ search of the segmentation (``-v`` of fit and info): one row per Nc tried."""
    seg = model.info()["segmentation"]
    rows = [("", "Nc", "theta", "cut points", "coverage", "labels", "mean subseq.", "reach", "hold", "connected")]
    for t in seg["tries"]:
        rows.append(("*" if t.get("chosen") else "", str(t["medoids"]), f"{t['theta']:.4g}", str(t["cut_points"]),
                     f"{t['coverage']:.0%}", str(t["labels_covered"]), f"{t['mean_segment_s']:.2f} s",
                     f"{t['reach_s']:.2f} s", f"{t['hold']:.0%}" if "hold" in t else "-",
                     "yes" if t["connected"] else "no"))
    widths = [max(len(r[k]) for r in rows) for k in range(len(rows[0]))]
    lines = ["  ".join(c.rjust(w) for c, w in zip(r, widths)).rstrip() for r in rows]
    return (f"Nc / theta search ({seg['k_medoids']}; * = chosen; reach: the longest shortest route from a cut point "
             "to a label, on the graph as searched, before medoids are merged (the longest wait above is from any "
             "subsequence start, on the final graph); hold: the least share of a label's subsequences on a loop "
             "showing it):\n"
            + "\n".join(lines) + f"\nwaypoints {seg.get('waypoints', 0)}, merged medoids {seg['merged_medoids']}, "
            f"pruned clusters {seg['pruned_clusters']}")


def _latencies(tl) -> list[dict]:
    """Every command change of a timeline with its label name and the time until it showed (None: not reached)."""
    from .evaluation.metrics import command_latencies

    return [{"label": tl.label_names[d["label"]], "time_s": round(d["time_s"], 3),
             "reached_after_s": None if d["latency_s"] is None else round(d["latency_s"], 3)}
            for d in command_latencies(tl.command, tl.label, tl.fps)]


def _reach_lines(lat: list[dict]) -> list[str]:
    return [f"  {d['label']:>10s} requested at {d['time_s']:6.2f} s -> "
            + ("not reached" if d["reached_after_s"] is None else f"reached after {d['reached_after_s']:.2f} s")
            for d in lat]


# --------------------------------------------------------------------------- fit parameters

def _param_option(p: Param):
    """The ``mimic fit`` option of one fit parameter (a string, checked by :meth:`Param.check`; None: not given)."""
    metavar = ("|".join(p.choices) if p.kind is str else ("INTEGER" if p.kind is int else "NUMBER")
               + ("|auto" if p.auto else ""))
    shown = p.default if isinstance(p.default, str) or p.default is None else f"{p.default:g}"
    return typer.Option(None, p.option, metavar=metavar, help=p.help, show_default=shown or False)


def _with_fit_params(fn):
    """``fn`` with one option per :data:`mimic.params.PARAMS` field added to its signature.

    Their values reach ``fn`` in its ``**params`` (None where not given), so every fit parameter is
    reachable from the command line and the list of them has one home, the table.
    """
    sig = inspect.signature(fn)
    own = [p for p in sig.parameters.values() if p.kind is not inspect.Parameter.VAR_KEYWORD]
    clash = sorted({p.name for p in own} & set(PARAMS))
    if clash:
        raise TypeError(f"{fn.__name__} declares {', '.join(clash)} itself: fit parameters come from "
                        "mimic.params.PARAMS")
    made = [inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=_param_option(p), annotation=Optional[str])
            for name, p in PARAMS.items()]
    fn.__signature__ = sig.replace(parameters=own + made)
    return fn


def _read_config(path: Path) -> dict:
    """Fit parameters from a TOML file whose keys are :data:`~mimic.params.PARAMS` names (checked)."""
    import tomllib

    size = path.stat().st_size
    if size > CONFIG_MAX_BYTES:
        raise MimicError(f"{path}: {size} bytes is too large for a config file (at most {CONFIG_MAX_BYTES})")
    try:
        data = tomllib.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError:
        raise MimicError(f"{path}: a config file must be UTF-8 text (TOML)") from None
    except tomllib.TOMLDecodeError as exc:
        raise MimicError(f"{path}: not valid TOML ({exc})") from None
    out = {}
    for key, value in data.items():
        if key not in PARAMS:
            raise MimicError(f"{path}: unknown key {key[:40]!r}; the keys are the fit parameters: {', '.join(PARAMS)}")
        p = PARAMS[key]
        if isinstance(value, str) and p.kind is not str and not (p.auto and value.strip().lower() == "auto"):
            raise MimicError(f"{path}: {key} must be {p.rule()}, got the string {value[:40]!r}")
        if not isinstance(value, (str, int, float)):
            raise MimicError(f"{path}: {key} must be {p.rule()}, got {type(value).__name__} {str(value)[:40]}")
        out[key] = p.check(value, f"{path}: {key}")
    return out


def _fit_values(config: Path | None, given: dict) -> dict:
    """The fit parameters: the file's (``--config``), overridden by the options given on the command line."""
    from .params import validate

    values = _read_config(config) if config is not None else {}
    values.update(validate({k: v for k, v in given.items() if v is not None}, cli=True))
    return values


# --------------------------------------------------------------------------- commands

@_command
@_with_fit_params
def fit(inputs: List[Path] = typer.Argument(..., metavar="INPUT", help="Input files (BVH, C3D, landmarks, video); "
                                            "one clip each."),
        output: Path = typer.Option(..., "-o", "--output", metavar="PATH", help="Model file to write (.npz)."),
        config: Optional[Path] = typer.Option(None, "--config", metavar="FILE.toml", help="Fit parameters from a TOML "
                                              "file whose keys are the parameter names (blend_s = 0.3, medoids = "
                                              "'auto' ...); options given on the command line override it."),
        fps: Optional[float] = typer.Option(None, metavar="NUMBER", help="Resample inputs to this frame rate."),
        labels: Optional[Path] = typer.Option(None, metavar="CSV", help="CSV file,start_s,end_s,label overriding "
                                              "file-stem labels."),
        audio: List[Path] = typer.Option([], "--audio", metavar="WAV", help="Sound file paired with each landmark "
                                         "input, in order: the listener model's audio classes (paper §IX-C)."),
        points: Optional[str] = typer.Option(None, metavar="SET", help="Landmark points: contour44, all or a comma "
                                             "list of indices."),
        audio_classes: Optional[int] = typer.Option(None, metavar="INTEGER", help="Audio classes Ns (k-means over the "
                                                    "MFCC frames) with --audio (default "
                                                    f"{OPTIONS['audio_classes'].default})."),
        size: Optional[str] = typer.Option(None, "--size", metavar="WxH", help="Video only: resize frames to "
                                           "WIDTHxHEIGHT (e.g. 185x140)."),
        auto_labels: Optional[str] = typer.Option(None, "--auto-labels", metavar="SPEC", help="Label frames from the "
                                                  "data: video by lean, sector:N or brightness:N "
                                                  "(mimic.inputs.quantise); BVH by heading:N, speed:N or "
                                                  "heading:N,speed:M (mimic.inputs.steering)."),
        mirror: Optional[bool] = typer.Option(None, "--mirror/--no-mirror", help="BVH only: also learn from every "
                                              "clip mirrored left-right (turns both ways; mimic.ops.mirror). "
                                              "Default: on with heading:N labels, off otherwise."),
        reverse: bool = typer.Option(False, "--reverse", help="Video only: also learn from every clip played backwards "
                                     "(a time-lapse that opens can then close)."),
        feet: Optional[str] = typer.Option(None, "--feet", metavar="NAME,NAME", help="BVH only: the ankle joints whose "
                                           "contacts are locked (default: found by name and shape)."),
        dask: Optional[str] = typer.Option(None, "--dask", metavar="CLUSTER", help="Fit on a Dask cluster: local, "
                                           "local:N (N worker processes) or a scheduler address (tcp://host:8786); "
                                           "the workers read the inputs from shared storage (docs/scale.md)."),
        reference_sources: bool = typer.Option(False, "--reference-sources", help="Video only: store the input "
                                               "files' paths and SHA-256 instead of the videos; loading needs them, "
                                               "unchanged (at the same path or beside the model)."),
        as_json: bool = _json_flag("model.info() with the output path and the stage timings"),
        quiet: bool = _quiet(),
        verbose: bool = _verbose("the Nc / theta search of the segmentation"),
        **params):
    """Fit a motion model to recorded motion."""
    if output.suffix.lower() != ".npz":
        raise MimicError(f"{output}: model files end in .npz")
    if fps is not None:
        fps = check_option("fps", fps, cli=True)
    params = _fit_values(config, params)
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
    with _Report(quiet, verbose) as rep, _transaction(*inputs, labels, config, *audio) as tx:
        tx.reserve(output)
        client = None
        if dask is not None:
            from .distributed import connect

            rep("connecting to the Dask cluster")
            client = connect(dask)
        try:
            model = _fit(inputs, fps, labels, audio, points, audio_classes, size, auto_labels, params, client, rep,
                         mirror=mirror, reverse=reverse, feet=feet)
        finally:
            if client is not None:
                from .distributed import close

                close(client)
        rep("writing the model file")
        model.save(output, reference_sources=reference_sources)
    if as_json:
        print(json.dumps({**model.info(), "output": str(output), "elapsed_s": round(rep.elapsed, 3),
                          "stages": rep.timings}, indent=2))
    elif not quiet:
        print(_summary(model, shortfall=False))      # (the warning below says it)
        if verbose:
            print(_search_table(model))
        print(f"model written to {output} (fitted in {rep.elapsed:.1f} s)")
    _warn_unreachable(model)          # a warning: printed whatever -q or --json say


def _warn_unreachable(model) -> None:
    """A warning line when the automatic Nc / θ search found no graph that meets its criteria (the
    model may only loop), and one for each label that no state of the fitted model can reach (it
    cannot be steered to)."""
    i = model.info()
    short = _search_shortfall(i)
    if short:
        warn(short)
    for name, v in i.get("unreachable_labels", {}).items():
        if v["best_wait_s"] is None:            # no state reaches it
            hint = ("a larger --theta trades smoothness for reach" if i["theta_auto"] else
                    "a larger --theta or fewer --medoids may connect it")
            warn(f"label {name}: {v['why']}; commands for it will not be followed: {hint}")


def _import_kmedoids_alone() -> None:
    """Import ``kmedoids`` without the scikit-learn base classes of its ``KMedoids`` estimator.

    Its package imports scikit-learn (and so ``scipy.stats``) only to give ``KMedoids`` sklearn's
    base classes, and falls back to ``object`` when that import fails: about 1.0 s of a 2.8 s
    ``mimic fit`` of the bundled walks.  The fit calls ``kmedoids.fasterpam`` only, so in this
    command's process the import is made to fail while ``kmedoids`` loads; scikit-learn itself stays
    importable (nothing is left in ``sys.modules``) for the stages that use it.
    """
    import importlib.abc

    if "kmedoids" in sys.modules or "sklearn" in sys.modules:
        return

    class _NoSklearn(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name == "sklearn" or name.startswith("sklearn."):
                raise ImportError("scikit-learn is not needed for kmedoids.fasterpam")
            return None

    blocker = _NoSklearn()
    sys.meta_path.insert(0, blocker)
    try:
        import kmedoids  # noqa: F401
    finally:
        sys.meta_path.remove(blocker)


def _fit(inputs, fps, labels, audio, points, audio_classes, size, auto_labels, params, client, prog,
         mirror=None, reverse=False, feet=None):
    """Read the inputs (on the cluster's workers with a client) and fit the model."""
    from .formats.registry import adapter_for_path, read_inputs
    from .model import MotionModel

    _import_kmedoids_alone()

    prog("reading inputs")
    seed = params.get("seed", PARAMS["seed"].default)
    vopts = _video_options(inputs, size, auto_labels, labels)
    if mirror is not None:
        if any(adapter_for_path(p).name != "bvh" for p in inputs):
            raise MimicError(f"--{'' if mirror else 'no-'}mirror applies to BVH inputs only")
        vopts["mirror"] = mirror
    if reverse:
        if any(adapter_for_path(p).name != "video" for p in inputs):
            raise MimicError("--reverse applies to video inputs only")
        vopts["reverse"] = True
    if feet is not None:
        if any(adapter_for_path(p).name != "bvh" for p in inputs):
            raise MimicError("--feet applies to BVH inputs only")
        vopts["feet"] = [f.strip() for f in feet.split(",") if f.strip()]
        if not vopts["feet"]:
            raise MimicError(f"--feet needs joint names, NAME,NAME; got {feet[:40]!r}")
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
            fs = read_inputs(inputs, progress=prog, **opts)
    return MotionModel(**params).fit(fs, progress=prog, client=client)


@_command
def synth(model_path: Path = typer.Argument(..., metavar="MODEL", help="Model file from 'mimic fit'."),
          output: Path = typer.Option(..., "-o", "--output", metavar="PATH", help="Output file (its suffix picks the "
                                      "format: .bvh, .glb, .gltf, .c3d, .mp4, .webm, .gif, .npz, .csv by model)."),
          seconds: Optional[float] = typer.Option(None, metavar="NUMBER", help="Length of the output in seconds "
                                                  "(default with --audio: the audio's)."),
          max_seconds: Optional[float] = _option("max_seconds", None, metavar="NUMBER",
                                                 help=OPTIONS["max_seconds"].help,
                                                 show_default=f"{OPTIONS['max_seconds'].default:g}"),
          audio: Optional[Path] = typer.Option(None, "--audio", metavar="WAV", help="Driving sound file for a face "
                                               "model fitted with --audio."),
          command: List[str] = typer.Option([], "--command", metavar="LABEL@SECONDS", help="Request LABEL from that "
                                            "time on."),
          seed: int = _option("seed", metavar="INTEGER"),
          lookahead: Optional[int] = typer.Option(None, metavar="INTEGER", help="Trellis lookahead m (default: the "
                                                  "model's)."),
          timeline: Optional[Path] = typer.Option(None, metavar="CSV", help="Also write the timeline as CSV."),
          frames: Optional[Path] = typer.Option(None, "--frames", metavar="DIR", help="Video only: also write every "
                                                "frame as PNG into this new folder."),
          loop: bool = typer.Option(False, "--loop", help="Video and face models: a seamless loop of about --seconds "
                                    "(the last frame leads to the first through a real transition)."),
          as_json: bool = _json_flag("the files written, frames, seconds, transitions and every command's reach "
                                     "time"),
          quiet: bool = _quiet(),
          verbose: bool = _verbose("when every command was reached")):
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
    with _Report(quiet, verbose) as rep, _transaction(model_path, audio) as tx:
        tx.reserve(output, timeline, dirs=[frames])
        rep("loading the model")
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
            rep("reading the driving sound")
            audio_s, cmds = audio_commands(model, audio)
            length = audio_s if seconds is None else seconds
            output_frames(length, model.fps_, max_seconds, cli=True)
            rep("planning")
            tl = model.synthesize(length, cmds, seed=seed, lookahead=lookahead, strict=False, max_seconds=max_seconds)
            model.render(tl, output, audio=audio, progress=rep)
        else:
            if seconds is None:
                raise MimicError("give --seconds (or --audio to follow a driving sound file)")
            n = output_frames(seconds, model.fps_, max_seconds, cli=True)
            for t, label in cmds:
                if int(round(t * model.fps_)) >= n:
                    raise MimicError(f"--command {label}@{t:g} comes after the end of the output "
                                     f"(--seconds {seconds:g})")
            rep("planning")
            tl = model.synthesize(seconds, cmds, seed=seed, lookahead=lookahead, max_seconds=max_seconds,
                                  **({"loop": True} if loop else {}))
            model.render(tl, output, progress=rep, **({"frames_dir": frames} if frames is not None else {}))
        if timeline is not None:
            rep("writing the timeline")
            with atomic_output(timeline) as tmp:
                tmp.write_text(tl.to_csv())
    lat = _latencies(tl)
    if as_json:
        files = [str(p) for p in (output, timeline, frames) if p is not None]
        print(json.dumps({"output": str(output), "files": files, "format": model.format_, "frames": len(tl),
                          "fps": tl.fps, "seconds": round(len(tl) / tl.fps, 6), "transitions": len(tl.transitions()),
                          "seed": seed, "commands": lat, "elapsed_s": round(rep.elapsed, 3), "stages": rep.timings},
                         indent=2))
    elif not quiet:
        print(f"{len(tl)} frames ({len(tl) / tl.fps:.2f} s) with {len(tl.transitions())} blended transitions "
              f"written to {output}" + (f"; timeline in {timeline}" if timeline else ""))
        if verbose:
            print("\n".join(_reach_lines(lat)) if lat else "no commands")
    missed = [d for d in lat if d["reached_after_s"] is None]
    if missed and audio is None:          # a driving sound's classes change faster than any model follows
        # a warning: printed whatever -q or --json say
        warn(f"{len(missed)} of {len(lat)} commands not reached before the next one or the end: "
             + ", ".join(f"{d['label']}@{d['time_s']:g}" for d in missed[:5]) + (", ..." if len(missed) > 5 else "")
             + " (mimic info MODEL says how long each label can take to reach)")


@_command
def info(model_path: Path = typer.Argument(..., metavar="MODEL", help="Model file from 'mimic fit'."),
         as_json: bool = _json_flag("model.info()"),
         quiet: bool = _quiet(),
         verbose: bool = _verbose("the Nc / theta search of the segmentation")):
    """Print a fitted model's parameters and statistics (with -q: only check that it loads)."""
    from .model import MotionModel

    with _Report(quiet, verbose) as rep:
        rep("loading the model")
        m = MotionModel.load(model_path)
    if as_json:
        print(json.dumps(m.info(), indent=2))
    elif not quiet:
        print(_summary(m))
        i = m.info()
        print(f"alpha {i['alpha']}, PDF tolerance {i['pdf_tolerance']} nats, lookahead {i['lookahead']}, "
              f"velocity weight {i['velocity_weight']}, blend {i['blend_frames']} frames, seed {i['seed']}")
        print(f"k-medoids: {i['segmentation']['k_medoids']}; merged medoids {i['segmentation']['merged_medoids']}, "
              f"pruned clusters {i['segmentation']['pruned_clusters']}")
        if verbose:
            print(_search_table(m))


@_command
def evaluate(model_path: Path = typer.Argument(..., metavar="MODEL", help="Model file from 'mimic fit'."),
             output: Path = typer.Argument(..., metavar="SYNTH_OUTPUT", help="A file written by 'mimic synth'."),
             timeline: Optional[Path] = typer.Option(None, metavar="CSV", help="The timeline CSV from 'mimic synth "
                                                     "--timeline'."),
             as_json: bool = _json_flag("the report"),
             quiet: bool = _quiet(),
             verbose: bool = _verbose()):
    """Objective quality, novelty and responsiveness of synthesized output."""
    from .evaluation.evaluate import evaluate as run_evaluate
    from .evaluation.report import print_report
    from .model import MotionModel

    with _Report(quiet, verbose) as rep:
        rep("loading the model")
        m = MotionModel.load(model_path)
        rep("measuring the output")
        result = run_evaluate(m, output, timeline)
    if as_json:
        print(json.dumps(result, indent=2))
    elif not quiet:
        print_report(result)


@_command
def plot(model_path: Path = typer.Argument(..., metavar="MODEL", help="Model file from 'mimic fit'."),
         out: Path = typer.Option(..., "--out", metavar="DIR", help="Folder for the figures (created if new; its "
                                  "parent must exist)."),
         timeline: Optional[Path] = typer.Option(None, metavar="CSV", help="A timeline CSV: adds the responsiveness "
                                                 "histogram."),
         fmt: str = typer.Option("png", "--format", metavar="png|svg|pdf", help="File format of the figures."),
         dpi: Optional[int] = typer.Option(None, "--dpi", metavar="INTEGER", help="Resolution of PNG output, dots per "
                                           "inch (default: mimic.evaluation.plot.DPI)."),
         quiet: bool = _quiet(),
         verbose: bool = _verbose()):
    """Diagnostic plots: pose space, distance to medoids, transition matrix."""
    from .evaluation.plot import plot_model
    from .model import MotionModel

    with _Report(quiet, verbose) as rep, _transaction(model_path, timeline):
        rep("loading the model")
        m = MotionModel.load(model_path)
        tl = None
        if timeline is not None:
            tl = m.read_timeline(timeline)
        rep("drawing the figures")
        written = plot_model(m, out, tl, fmt=fmt, **({"dpi": dpi} if dpi is not None else {}))
    if not quiet:
        for p in written:
            print(f"wrote {p}")


@_command
def serve(model_path: Path = typer.Argument(..., metavar="MODEL", help="Model file from 'mimic fit'."),
          host: str = typer.Option("127.0.0.1", metavar="ADDRESS", help="Address to listen on (loopback unless "
                                   "--allow-remote)."),
          port: int = _option("port", metavar="INTEGER"),
          no_browser: bool = typer.Option(False, "--no-browser", help="Do not open the default browser."),
          allow_remote: bool = typer.Option(False, "--allow-remote", help="Permit a non-loopback --host."),
          max_sessions: int = _option("max_sessions", metavar="INTEGER"),
          seed: int = typer.Option(0, metavar="INTEGER", help="Seed of the first viewer session (later sessions count "
                                   "up)."),
          quiet: bool = _quiet(),
          verbose: bool = _verbose("the server's log of every request")):
    """Interactive viewer in the browser: steer the model live with keys, pointer, webcam or microphone."""
    from .model import MotionModel
    from .viewer.server import bind_socket, serve as run_viewer

    port = check_option("port", port, cli=True)
    max_sessions = check_option("max_sessions", max_sessions, cli=True)
    seed = check_option("seed", seed, cli=True)
    bind_socket(host, port, allow_remote).close()    # refuse a remote host before loading anything
    with _Report(quiet, verbose) as rep:
        rep("loading the model")
        model = MotionModel.load(model_path)
    run_viewer(model, host=host, port=port, open_browser=not no_browser, allow_remote=allow_remote, seed=seed,
               max_sessions=max_sessions, verbose=verbose, **({"ready": lambda url: None} if quiet else {}))


@_command
def demo(out: Optional[Path] = typer.Option(None, "--out", metavar="DIR", help="Write the synthesized BVH and "
                                            "timeline into this folder (created if new; its parent must exist) and "
                                            "exit."),
         seconds: float = typer.Option(40.0, metavar="NUMBER", help="Length of the demo motion."),
         seed: int = _option("seed", metavar="INTEGER"),
         port: int = _option("port", metavar="INTEGER", help="Viewer port (without --out)."),
         no_browser: bool = typer.Option(False, "--no-browser", help="Serve the viewer without opening a browser."),
         quiet: bool = _quiet(),
         verbose: bool = _verbose("the model's summary")):
    """Style-switching walks from the bundled CMU motion capture: the browser viewer, or files with --out.

    Either way it first plays the styles in turn and reports how long each switch took.
    """
    from .params import output_frames

    seed = check_option("seed", seed, cli=True)
    port = check_option("port", port, cli=True)
    output_frames(seconds, 30.0, cli=True)
    if out is not None and not out.parent.is_dir():
        raise MimicError(f"{out}: the folder {out.parent} does not exist")
    sock = None
    if out is None:                  # the viewer's port first: a busy port fails before the fit, not after
        from .viewer.server import bind_socket

        sock = bind_socket("127.0.0.1", port)
    try:
        model = _demo_run(seconds, seed, out, quiet, verbose)
    except BaseException:
        if sock is not None:
            sock.close()
        raise
    if out is None:
        from .viewer.server import serve as run_viewer

        run_viewer(model, host="127.0.0.1", port=port, open_browser=not no_browser, seed=seed,
                   verbose=verbose, sock=sock, **({"ready": lambda url: None} if quiet else {}))


def _demo_run(seconds: float, seed: int, out, quiet: bool, verbose: bool):
    """The demo's model (from the cache or fitted), its tour of the styles, its files with --out and its
    report; returns the model."""
    from .demo import demo_model
    from .formats.base import atomic_output, output_dir

    with _Report(quiet, verbose) as rep:
        rep("loading or fitting the demo model")
        _import_kmedoids_alone()
        model, cached, hit = demo_model(rep)
        styles = list(model.label_names_)
        step = seconds / (len(styles) + 1)
        cmds = [(round(step * (i + 1), 2), s) for i, s in enumerate(styles[1:] + styles[:1])]
        rep("planning")
        tl = model.synthesize(seconds, cmds, seed=seed)
        if out is not None:
            bvh, csv = out / "demo.bvh", out / "demo_timeline.csv"
            with _transaction():
                output_dir(out)
                model.render(tl, bvh, progress=rep)
                with atomic_output(csv) as tmp:
                    tmp.write_text(tl.to_csv())
    if cached is None:                  # a warning: printed whatever -q says
        warn(f"cannot write the demo's cache ({hit}); it is fitted again next time (MIMIC_CACHE sets the folder)")
    if not quiet:
        lat = _latencies(tl)
        print(_switch_headline(lat, seconds))
        print(_worst_case(model.info()["worst_wait_s"]))
        print("\n".join(_reach_lines(lat)))
        if cached is None:
            print("model: fitted the bundled CMU walks; not cached")
        else:
            print(("model: loaded from the cache " if hit is True else "model: fitted the bundled CMU walks; cached at ")
                  + str(cached))
        if verbose:
            print(_summary(model))
        if out is not None:
            fr = tl.frame_index()
            print(f"wrote {bvh} ({len(tl)} frames, {len(tl.transitions())} transitions, "
                  f"{len(set(fr.tolist()))} distinct source frames) and {csv}")
    return model


def _switch_headline(lat: list[dict], seconds: float) -> str:
    """The demo's first line: how long the style switches of this run took."""
    took = sorted(d["reached_after_s"] for d in lat if d["reached_after_s"] is not None)
    missed = len(lat) - len(took)
    if not took:
        return f"no style switch was reached in the {seconds:g} s run ({len(lat)} requested)"
    median = took[len(took) // 2] if len(took) % 2 else 0.5 * (took[len(took) // 2 - 1] + took[len(took) // 2])
    span = f"{took[0]:.1f}–{took[-1]:.1f} s" if len(took) > 1 else f"{took[0]:.1f} s"
    return (f"style switches took {span}, median {median:.1f} s over {len(took)} "
            f"request{'s' if len(took) != 1 else ''} in a {seconds:g} s run"
            + (f"; {missed} not reached before the next request" if missed else ""))


def _worst_case(worst: dict) -> str:
    """The demo's second line: the longest wait the model's graph allows (shortest route, worst start)."""
    known = {k: v for k, v in worst.items() if v is not None}
    text = "worst case from the model's graph: "
    if known:
        k = max(known, key=known.get)
        text += f"up to {known[k]:.1f} s ({k}) from the least favourable subsequence along the shortest route"
    never = [k for k, v in worst.items() if v is None]
    if never:
        text += ("; " if known else "") + ", ".join(never) + " not reachable from every subsequence"
    return text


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

    Errors are one line on stderr; library warnings go through :func:`mimic.errors.warn`.  No
    arguments at all is ``mimic --help``.
    """
    import warnings

    import typer.main

    args = sys.argv[1:] if args is None else [str(a) for a in args]
    with warnings.catch_warnings(), terminate_raises():
        warnings.simplefilter("default")
        warnings.showwarning = _showwarning
        try:
            cmd = typer.main.get_command(app)
            with cmd.make_context("mimic", list(args) or ["--help"], terminal_width=HELP_WIDTH,
                                  max_content_width=HELP_WIDTH) as ctx:
                cmd.invoke(ctx)
            return 0
        except MimicError as exc:
            _error(str(exc))
            return 2
        except KeyboardInterrupt as exc:
            signum = exc.signum if isinstance(exc, Interrupted) else 2
            print("mimic: interrupted", file=sys.stderr)
            return 128 + signum
        except BrokenPipeError:                             # `mimic ... | head`: the reader left
            _silence_stdout()
            return 141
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


def _silence_stdout() -> None:
    """Point stdout at /dev/null (after a broken pipe, so that the final flush at exit stays quiet)."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, fd)
    os.close(devnull)


def _error(msg: str) -> None:
    print(f"mimic: error: {' '.join(msg.split())}", file=sys.stderr)


def main() -> None:
    """The ``mimic`` console script: :func:`run` on ``sys.argv``, exiting with its status unless that is 0."""
    code = run()
    if code:
        sys.exit(code)


if __name__ == "__main__":
    main()
