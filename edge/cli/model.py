"""`gesturelink model check`: whether a model file computes on this CPU what it computed where it was made.

    gesturelink model check models/gesture.int8.onnx --json
"""

from __future__ import annotations

import json
from pathlib import Path

import typer

from edge.cli.common import app

model_app = typer.Typer(no_args_is_help=True, help="Model files: check one on this CPU.")
app.add_typer(model_app, name="model")


@model_app.command("check")
def check(
    model: Path = typer.Argument(..., help="an ONNX model file with a gesturelink contract"),
    json_out: bool = typer.Option(False, "--json", help="print the result as JSON instead of lines"),
) -> None:
    """Run the model's probe (a short real recording and its fp32 probabilities, in the file) on this CPU and print
    the CPU's deciding features, the int8 kernel ONNX Runtime takes, the largest difference and a verdict. Exit 0
    when the probe passes, 1 when it fails or the file has none.

    Example: gesturelink model check models/gesture.int8.onnx
    """
    from edge import cpu
    from edge.model import check_file

    contract, result = check_file(model)
    features = cpu.read_features()
    if json_out:
        typer.echo(json.dumps({"model": str(model), "model_id": contract.model_id, "kind": contract.kind,
                               "cpu_model": features.model_name, "cpu_flags": features.flags}
                              | result.model_dump(mode="json"), indent=1))
    else:
        diff = "-" if result.max_diff is None else f"{result.max_diff:.2g}"
        for line in (f"model:       {model} ({contract.model_id}, {contract.kind}, {contract.quantization})",
                     f"cpu:         {features.model_name or '?'}; {result.cpu}",
                     f"int8 kernel: {result.kernel}",
                     f"probe:       {result.windows} windows, largest |p - fp32| {diff} (tolerance "
                     f"{result.tolerance:g})",
                     f"verdict:     {result.verdict.upper()}"):
            typer.echo(line)
    raise typer.Exit(0 if result.verdict == "pass" else 1)
