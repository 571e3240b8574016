"""The benchmark's figures as Markdown: what the CLI prints, runs/benchmark.md holds and the README quotes."""

from __future__ import annotations

from typing import Any

CATEGORIES = ("static", "coarse", "fine", "dynamic")  # reaction per category, as export.evaluate.reaction_ms gives it


def markdown(fig: dict[str, Any]) -> str:
    m = fig["machine"]
    load = lambda k: ", ".join(f"{x:g}" for x in m[k]) if m.get(k) else "?"  # noqa: E731
    lines = [f"Machine: {m['processor']}, {m['cpus']} CPUs, {m['platform']}; Python {m['python']}, ONNX Runtime "
             f"{m['onnxruntime']}. Load average (1, 5, 15 min) {load('load_average_start')} at the start, "
             f"{load('load_average_end')} at the end; started {fig['started_utc']}.", ""]
    lines += [f"- {name}: {line}" for name, line in fig.get("model_check", {}).items()] + [""]
    lines += _per_call(fig) + [""]
    for e in fig.get("end_to_end", []):
        lines += _end_to_end(e) + [""]
    lines += _accuracy(fig)
    return "\n".join(lines)


def _ms(v: float | None) -> str:
    return "" if v is None else f"{v:.3f}" if v < 10 else f"{v:.1f}"


def _per_call(fig: dict[str, Any]) -> list[str]:
    lim = fig["limit"]
    rate = lim["matmul"]
    out = ["Per call, batch 1 (a window model per window, a stream model per step of `stride` frames); per frame = "
           "per call / stride. Each variant in a process of its own: load time, peak resident memory (and its "
           "growth from loading and running the model). Limit: the call's multiply-adds at this box's single-core "
           f"rate, {rate['gflops_best']:.1f} GFLOP/s (numpy float32 {rate['n']}x{rate['n']} matmul, one thread, "
           f"best of {rate['repeats']}; median {rate['gflops_median']:.1f}), measured in this run.", "",
           "| variant | per | p50 ms | p95 ms | p99 ms | per frame p50 ms | load ms | peak RSS MB (+model) | "
           "file KB | p50 / limit |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in fig["rows"]:
        limit_ms = lim["models"][r["model"]]["limit_ms"]
        if "error" in r:  # the row's own process failed: said in its place
            out.append(f"| {r['name']} | failed: {r['error']} |||||||||")
            continue
        out.append(f"| {r['name']} | {r['unit']} | {_ms(r['p50'])} | {_ms(r['p95'])} | {_ms(r['p99'])} | "
                   f"{_ms(r['p50'] / r['stride'])} | {r['load_ms']:.0f} | {r['peak_rss_mb']:.0f} "
                   f"(+{r['rss_delta_mb']:.0f}) | {r['bytes'] / 1024:.0f} | {r['p50'] / limit_ms:.1f}x |")
    for r in fig["rows"]:
        rec = r.get("recognizer")
        if rec:
            p = rec["per_frame"]
            out.append(f"| {r['model']}: the whole recognizer (features, ring, ORT, decoder), {r['threads']} thread "
                       f"| frame | {_ms(p['p50'])} | {_ms(p['p95'])} | {_ms(p['p99'])} | {_ms(p['mean'])} (mean) "
                       f"|  |  |  |  |")
    for r in fig["rows"]:
        idle = r.get("after_idle")
        if idle:
            limit_ms = lim["models"][r["model"]]["limit_ms"]
            out.append(f"| {r['name']}, each call after {idle['idle_ms']:g} ms asleep (the live loop's rhythm) | "
                       f"{r['unit']} | {_ms(idle['p50'])} | {_ms(idle['p95'])} | {_ms(idle['p99'])} |  |  |  |  | "
                       f"{idle['p50'] / limit_ms:.1f}x |")
    ref = lim.get("idle_reference")
    if ref:
        hot, cold = ref["back_to_back"], ref["after_idle"]
        out.append(f"| *this machine waking: {ref['what']}, back to back p50 / p99 {hot['p50'] * 1e3:.0f} / "
                   f"{hot['p99'] * 1e3:.0f} us; after {ref['idle_ms']:g} ms asleep* | product | {_ms(cold['p50'])} | "
                   f"{_ms(cold['p95'])} | {_ms(cold['p99'])} |  |  |  |  |  |")
    for live in fig.get("live loops", []):
        inf, name = live["stages_ms"].get("infer", {}), live["model"]["path"].rsplit("/", 1)[-1]
        model = lim["models"].get(name, {})
        ratio = f"{inf['p50'] / model['limit_ms']:.1f}x" if inf and model else ""
        per = ("window" if model.get("kind") == "window" else "step") if model else "call"
        scored = ", scores published" if live.get("scores_published") else ""
        out.append(f"| {name}: inference inside the live loop ({live['sensor_hz']:g} fps paced replay, one core"
                   f"{scored}) | "
                   f"{per} | {_ms(inf.get('p50'))} | {_ms(inf.get('p95'))} | {_ms(inf.get('p99'))} |  |  |  |  | "
                   f"{ratio} |")
    window_limit = next((v["limit_ms"] for v in lim["models"].values() if v["kind"] == "window"), None)
    pub_ratio = f"{fig['published_ms'] / window_limit:.0f}x" if window_limit else ""
    out.append(f"| *published method (Caputo et al., SHREC'21): quoted, not measured* | window | "
               f"{fig['published_ms']:g} |  |  |  |  |  |  | {pub_ratio} |")
    for name, v in lim["models"].items():
        meta = f"; the file's metadata says {v['macs_metadata'] / 1e6:.2f} M" if v.get("macs_metadata") else ""
        out.append(f"| *limit for {name}: {v['macs'] / 1e6:.2f} M multiply-adds (from its graph{meta}) at "
                   f"{rate['gflops_best']:.1f} GFLOP/s* | {'window' if v['kind'] == 'window' else 'step'} | "
                   f"{_ms(v['limit_ms'])} |  |  | {_ms(v['limit_ms'] / v['stride'])} |  |  |  | 1.0x |")
    for live in fig.get("live loops", []):
        out += ["", f"Live loop ({live['model']['path'].rsplit('/', 1)[-1]}, {live['duration_s']:.0f} s of a "
                    f"{live['sensor_hz']:g} fps replay, {live['input']}; "
                    + ("every window's scores published too" if live.get("scores_published") else
                       "publishing as the runtime does by default: events, heartbeat, status") + "): "
                    f"{live['counters']['drops']} dropped, lag p50 / p99 {live['lag_ms']['p50']:.2f} / "
                    f"{live['lag_ms']['p99']:.2f} ms, {live['cpu_fraction'] * 100:.1f} % of one core (Zenoh's "
                    f"threads included), keeps up: {live['keeps_up']}."]
    if fig.get("torch"):
        out += ["", fig["torch"]]
    return out


def _end_to_end(e: dict[str, Any]) -> list[str]:
    if "failed" in e:
        return [f"End to end ({e['model']}): FAILED: {e['failed']}"]
    if "skipped" in e:
        return [f"End to end ({e['model']}): skipped: {e['skipped']}."]
    out = [f"End to end over a loopback router ({e['model']}; router, controller with its cell, runtime replaying "
           f"at the recorded rate and this subscriber, each its own process): {e['recognised']} gestures recognised "
           f"of {len(e['performed'])} performed ({', '.join(e['performed'])}), {e['commands']} commands; bus: "
           f"{e['bus']['gaps']} gaps, {e['bus']['duplicates']} duplicates. Compute and transport, from the arrival "
           "at the source of the frame that completed each gesture:", "",
           "| to | n | p50 ms | p99 ms | max ms |", "|---|---|---|---|---|"]
    for key, what in e["what"].items():
        s = e["ms"].get(key)
        out.append(f"| {what} | " + (f"{s['n']} | {_ms(s['p50'])} | {_ms(s['p99'])} | {_ms(s['max'])} |" if s
                                     else "0 |  |  |  |"))
    out += ["", "Algorithmic delay, apart (sensor time, not compute):", "", "| delay | n | p50 ms | p99 ms | max ms |",
            "|---|---|---|---|---|"]
    delays = [("algorithmic", "the decoder's estimated onset to the frame it reported at"),
              ("reaction", "the performed gesture (static: its start; dynamic: its end) to that frame")]
    delays += [(f"reaction {c}", f"the same, {c} gestures") for c in ("static", "coarse", "fine")
               if e["ms"].get(f"reaction {c}")]
    for key, what in delays:
        s = e["ms"].get(key)
        out.append(f"| {what} | " + (f"{s['n']} | {s['p50']:.0f} | {s['p99']:.0f} | {s['max']:.0f} |" if s
                                     else "0 |  |  |  |"))
    return out


def validation_rows(validation: dict[str, Any]) -> tuple[list[dict[str, Any]], list[str]]:
    """The rows the model files carry (the shipping step writes a list into contract.training["validation"]; a
    {"rows": [...]} table is read too), each once: a kind's fp32 and int8 files carry the same rows. And the files
    that carry none."""
    rows: dict[tuple, dict[str, Any]] = {}
    missing = []
    for name, val in validation.items():
        got = val.get("rows") if isinstance(val, dict) else val
        if not got:
            missing.append(name)
        for r in got or []:
            rows.setdefault((r["model"], r["stride"], r["quantization"], r["fold"]), r)
    return [rows[k] for k in sorted(rows, key=str)], missing


def _accuracy(fig: dict[str, Any]) -> list[str]:
    out = ["Accuracy beside speed: the official SHREC'21 event metrics on the validation folds, from the shipped "
           "pipeline on each fold's held-out sequences, as the shipping step wrote them into the model files; "
           "reaction of the correct detections, static from the gesture's start, dynamic from its end:", ""]
    rows, missing = validation_rows(fig["validation"])
    if rows:
        out += ["| model | stride | quantization | fold | detection | false pos. | Jaccard | reaction p50 / p90 ms: "
                "static | coarse | fine | dynamic |", "|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in rows:
            react = r.get("reaction_ms", {})
            cells = [f"{react[c]['p50']:.0f} / {react[c]['p90']:.0f}" if "p50" in react.get(c, {}) else "-"
                     for c in CATEGORIES]
            out.append(f"| {r['model']} | {r['stride']} | {r['quantization']} | {r['fold']} | "
                       f"{r['detection_rate']:.3f} | {r['false_positive_rate']:.3f} | {r['jaccard']:.3f} | "
                       + " | ".join(cells) + " |")
    return out + ([""] if rows and missing else []) + [f"no validation figures in {name}" for name in missing]
