"""The whole system on one machine (what `make demo` runs).

    gesturelink demo --out runs/demo
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from edge.model import DEFAULT_MODEL
from edge.cli.common import _interrupt_on_stop, app


@app.command()
def demo(
    out: Path = typer.Option(Path("runs/demo"), "--out", help="folder for the timeline, action log, GIF and logs"),
    model: Path = typer.Option(DEFAULT_MODEL, "--model", help="ONNX model for the edge runtime"),
    seed: Optional[int] = typer.Option(None, "--seed", help="the synthetic operator's seed (default: the demo's)"),
    gif_copy: Optional[Path] = typer.Option(None, "--gif-copy", help="also copy the cell's GIF here"),
    display: Optional[str] = typer.Option(None, "--display", help="HOST:PORT of the operator display (default "
                                          "127.0.0.1 on a free port; off: none)"),
    rehearse: bool = typer.Option(False, "--rehearse", help="only show what the model recognises in the "
                                                             "performance, offline (exit 1 if not the script)"),
    operators: int = typer.Option(1, "--operators", min=1, max=10_000, help="with --rehearse: this many synthetic "
                                  "operators, seeds --seed, --seed + 1, ...; prints how many were recognised exactly"),
) -> None:
    """The whole system on one machine, in separate processes (what `make demo` runs): a Zenoh router, the
    controller with its simulated cell, the edge runtime replaying a synthetic operator's TWO, GRAB, EXPAND, the
    operator display (its URL is printed) and this process printing the timeline. Exits 0 when the tool is back in
    its slot.

    Example: gesturelink demo --out runs/demo --gif-copy docs/demo.gif
    """
    from edge.config import load
    from edge.rig.demo import DemoConfig, run as run_demo

    cfg = load(DemoConfig, None, {"out": str(out), "model": str(model), "script.seed": seed,
                                  "gif_copy": str(gif_copy) if gif_copy else None, "display": display})
    if rehearse:
        raise typer.Exit(_rehearse(cfg) if operators == 1 else _rehearse_many(cfg, operators))
    _interrupt_on_stop()
    result = run_demo(cfg, echo=typer.echo)
    typer.echo(result.summary())
    if not result.ok:
        typer.echo(f"gesturelink demo: {result.reason}", err=True)
    raise typer.Exit(result.exit_code)


@app.command()
def soak(
    minutes: float = typer.Option(10.0, "--minutes", help="minutes of soaking, after everything is up"),
    out: Path = typer.Option(Path("runs/soak"), "--out", help="folder for summary.json, soak.png and the logs"),
    model: Path = typer.Option(DEFAULT_MODEL, "--model", help="ONNX model for the edge runtime"),
) -> None:
    """The whole pipeline for N minutes at real time (what `make soak` runs): router, controller with the cell,
    the edge runtime on a synthetic hand, a synthetic operator fetching and returning tools; an independent
    subscriber counts gaps and duplicates on every key, RSS and CPU are sampled every 10 s. Exits 1 on any gap,
    lost command or RSS growth past the bound after warm-up.

    Example: gesturelink soak --minutes 10 --out runs/soak
    """
    from edge.config import load
    from edge.rig.soak import SoakConfig, run as run_soak

    cfg = load(SoakConfig, None, {"minutes": minutes, "out": str(out), "model": str(model)})
    _interrupt_on_stop()
    summary = run_soak(cfg, echo=typer.echo)
    typer.echo(f"\ngaps {summary['gaps']}  duplicates {summary['duplicates']}  commands lost "
               f"{summary['commands_lost']}  false safety holds {summary['false_safety_holds']}  "
               f"operator cycles {summary['operator'].get('cycles', 0)}")
    for name, p in summary["processes"].items():
        growth = p["rss_growth_after_warmup_mb"]
        judged = f"{growth:+.1f} MB after warm-up" if growth is not None else "growth not judged"
        typer.echo(f"{name:<11} RSS {p['rss_mb_start']:.1f} -> {p['rss_mb_end']:.1f} MB ({judged})  "
                   f"CPU {p['cpu_percent_mean']} %")
    typer.echo(f"{out / 'summary.json'}, {out / 'soak.png'}")
    if not summary["ok"]:
        typer.echo("gesturelink soak: FAILED: " + "; ".join(summary["failures"]), err=True)
        raise typer.Exit(1)
    if summary["rss_judged"]:
        typer.echo("ok")
    else:  # the other checks passed; a leak cannot be told from warm-up in so short a run
        typer.echo(f"ok, but RSS growth was not judged: that needs a run of at least "
                   f"{summary['limits']['rss_judged_after_s'] / 60:.0f} minutes (warm-up, then a minute)")


def _rehearse(cfg) -> int:
    from edge.rig.demo import performance
    from edge.rig.demo.run import require_model

    require_model(cfg.model)
    gestures, found = performance.rehearse(cfg.model, cfg.script)
    typer.echo(performance.format_rehearsal(gestures, found))
    return 0 if performance.in_order(cfg.script.labels, found) else 1


def _rehearse_many(cfg, operators: int) -> int:
    """One line per operator and the count recognised exactly (the script, nothing missed, nothing extra); exit 1
    unless every one was."""
    from edge.rig.demo import performance
    from edge.rig.demo.run import require_model
    from edge.model import OnnxModel

    require_model(cfg.model)
    model = OnnxModel(cfg.model)
    exact = 0
    for seed in range(cfg.script.seed, cfg.script.seed + operators):
        gestures, found = performance.rehearse(model, cfg.script.model_copy(update={"seed": seed}))
        ok = performance.exactly(cfg.script.labels, found)
        exact += ok
        lag = ", ".join(f"{g.label} {performance.reaction_s(g, gestures):+.2f} s" for g in found)
        typer.echo(f"operator {seed:>5}: {'exact ' if ok else 'WRONG '} {lag or 'nothing recognised'}")
    typer.echo(f"recognised exactly for {exact} of {operators} operators (seeds {cfg.script.seed}-"
               f"{cfg.script.seed + operators - 1}), model {cfg.model.name}")
    return 0 if exact == operators else 1

