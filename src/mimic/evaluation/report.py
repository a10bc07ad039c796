"""The ``mimic evaluate`` report: the evaluation dict as titled tables (rich on a terminal)."""
from __future__ import annotations

__all__ = ["format_report", "print_report"]


def _f(v, nd=3) -> str:
    if v is None:
        return "—"
    if isinstance(v, float):
        if v != 0 and (abs(v) >= 1e5 or abs(v) < 1e-3):
            return f"{v:.3g}"
        return f"{v:,.{nd}f}" if abs(v) < 100 else f"{v:,.0f}"
    return str(v)


def format_report(rep: dict) -> list[tuple[str, list[tuple[str, ...]]]]:
    """The report as titled sections of text rows (first row: the header)."""
    sections = []
    q = rep.get("quality")
    if q:
        for key in ("acceleration", "jerk", "frame_change"):
            if key not in q:
                continue
            rows = [("frames", "p50 out", "p50 src", "p99 out", "p99 src", "p99 ratio", "p99.9 out", "p99.9 src")]
            for part, d in q[key].items():
                o, s, r = d["output"], d["source"], d["ratio"]
                rows.append((part, _f(o["p50"]), _f(s["p50"]), _f(o["p99"]), _f(s["p99"]), _f(r["p99"], 2),
                             _f(o["p99.9"]), _f(s["p99.9"])))
            unit = {"acceleration": "units/s²", "jerk": "units/s³", "frame_change": "mean |Δ| per pixel"}[key]
            sections.append((f"{key.replace('_', ' ')} ({unit}; source = all source frames)", rows))
        fs = q.get("foot_skating")
        if fs:
            o, s = fs["output"], fs["source"]
            rows = [("metric", "output", "source")]
            for k, lab in (("mean_speed", "mean speed in contact (units/s)"), ("p95_speed", "p95 speed in contact"),
                           ("slide_per_s", "slide per second (units/s)"), ("contact_share", "contact share")):
                rows.append((lab, _f(o[k]), _f(s[k])))
            rows.append(("output / source mean speed", _f(fs["ratio"], 2), ""))
            rows.append(("in transitions / outside", _f(o.get("blend_ratio"), 2),
                         f"{_f(o.get('blend_mean_speed'))} / {_f(o.get('plain_mean_speed'))}"))
            sections.append(("foot skating (" + fs["rule"] + "; joints " + ", ".join(fs["joints"]) + ")", rows))
        fl = q.get("floor")
        if fl:
            rows = [("each second's lowest foot", "p5", "p95", "min", "max")]
            rows.append(("output", _f(fl["output_p5"]), _f(fl["output_p95"]), _f(fl["output_min"]), _f(fl["output_max"])))
            rows.append(("source", _f(fl["source_p5"]), _f(fl["source_p95"]), _f(fl["source_min"]), _f(fl["source_max"])))
            rows.append((f"seconds within source range ± {fl['margin_share_of_body_height']:.0%} of body height",
                         _f(fl["within"]), "", "", ""))
            sections.append(("floor (file units, up)", rows))
        r = q.get("root")
        if r:
            rows = [("metric", "value")]
            rows += [("largest step (units)", _f(r["max_step"])), ("source p99.9 step", _f(r["source_p99.9_step"])),
                     ("largest / source p99.9", _f(r["max_ratio"], 2)),
                     (f"jumps (> {r['jump_factor']:g} × source p99.9)", str(r["jumps"])),
                     ("jump frames", ", ".join(map(str, r["jump_frames"])) or "none")]
            sections.append((f"travel joint ({r.get('joint', 'root')}) trajectory", rows))
    st = rep.get("steering")
    if st:
        rows = [("metric", "value")]
        share = lambda v: "—" if v is None else f"{v:.0%}"  # noqa: E731
        rows += [("turn commands with the right heading sign", f"{share(st['right_sign_share'])} of "
                                                               f"{st['turn_commands']}"),
                 ("... counted from reaching the label", share(st["right_sign_after_reached_share"]))]
        rows += [(f"mean turn rate under {k} (deg/s, + = left)", _f(v, 1)) for k, v in st["mean_turn_rate_deg_s"].items()]
        for d in st["per_command"]:
            rows.append((f"  {d['label']} @ {d['time_s']:.2f} s", f"{d['heading_change_deg']:+.0f} deg in "
                                                                 f"{d['window_s']:.1f} s"))
        sections.append(("steering (heading change from each command to the next)", rows))
    if "novelty" in rep:
        n = rep["novelty"]
        rows = [("metric", "value")]
        rows += [("longest copied run", f"{n['longest_copy_frames']} frames ({n['longest_copy_s']:.2f} s)"),
                 ("mean copied run", f"{n['mean_copy_s']:.2f} s"),
                 ("distinct source frames", f"{n['distinct_source_frames']} of {n['source_frames']} "
                                            f"({n['source_share']:.1%})"),
                 ("frames inside transitions", f"{n['transition_share']:.1%}"),
                 ("transitions", f"{n['transitions']} ({n['transitions_per_min']:.1f} per minute)")]
        st = rep["stalls"]
        rows.append(("stalls (same frame repeated)", f"{st['runs']} runs, {st['frames']} frames, "
                                                     f"longest {st['longest_s']:.2f} s"))
        rp = rep["repetition"]
        where = "" if rp["longest_start_s"] is None else f" from {rp['longest_start_s']:.1f} s"
        rows.append((f"loops (frame re-shown within {rp['window_s']:g} s)",
                     f"{rp['share']:.1%} of frames, longest {rp['longest_s']:.2f} s{where}"))
        sections.append(("novelty", rows))
        r = rep["responsiveness"]
        if not r["commands"]:
            sections.append(("responsiveness", [("metric", "value"), ("commands", "none in the timeline")]))
            return sections
        rows = [("metric", "value")]
        rows += [("commands (reached / censored)", f"{r['commands']} ({r['reached']} / {r['censored']})"),
                 ("latency median / p95 / max (s)", f"{_f(r['median_s'], 2)} / {_f(r['p95_s'], 2)} / "
                                                    f"{_f(r['max_s'], 2)}"),
                 (f"success within {r['success_within_s']:g} s", "—" if r["success"] is None else f"{r['success']:.0%}"),
                 ("frames showing the requested label", "—" if r["on_label_share"] is None
                  else f"{r['on_label_share']:.1%}")]
        for d in r["per_command"]:
            rows.append((f"  {d['label']} @ {d['time_s']:.2f} s",
                         "not reached" if d["latency_s"] is None else f"{d['latency_s']:.2f} s"))
        sections.append(("responsiveness (command change → requested label shown)", rows))
    return sections


def print_report(rep: dict, file=None) -> None:
    """Print the report as rich tables (plain text when not on a terminal)."""
    from rich.console import Console
    from rich.table import Table

    con = Console(file=file, highlight=False, width=120)
    head = f"{rep['format']} output {rep['output']}"
    if rep.get("frames") is not None:
        head += f": {rep['frames']} frames ({rep.get('seconds', 0):.2f} s at {rep['fps']:g} fps)"
    con.print(head)
    if rep.get("units"):
        con.print(f"units: {rep['units']}")
    for k in ("note", "note_timeline"):
        if rep.get(k):
            con.print(rep[k])
    for title, rows in format_report(rep):
        con.print()
        con.print(title)
        t = Table(box=None, pad_edge=False, show_edge=False)
        for i, h in enumerate(rows[0]):
            t.add_column(h, justify="left" if i == 0 else "right")
        for r in rows[1:]:
            t.add_row(*r)
        con.print(t)
