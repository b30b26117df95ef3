"""`mrpm export`: a trained run's best team as a TorchScript or ONNX file that flies from
the observation alone."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer
import yaml

from ..export import FORMATS
from .options import Case, Json, Quiet, emit_json, setup_compute


def export(
    run: Annotated[Path, typer.Argument(metavar="RUN", help="A training run folder: export its best team x*.")],
    fmt: Annotated[str, typer.Option("--format", metavar="torchscript|onnx", help="torchscript: torch.jit.load(FILE)(obs); onnx: onnxruntime (pip install 'mrpm[onnx]').")] = "torchscript",
    out: Annotated[Path, typer.Option("--out", metavar="FILE", help="The file to write (replaced if it exists).")] = ...,
    case: Case = None,
    threads: Annotated[Optional[int], typer.Option("--threads", min=1, help="torch intra-op threads (default 1).")] = None,
    as_json: Json = False,
    quiet: Quiet = False,
) -> None:
    """Write a run's best team x* (its input transform and actors, MLP or entity encoder) to
    FILE: obs (batch, n_def, 10 (n_def + n_int)) float32, as the scene observes (SPEC §1),
    -> actions (batch, n_def, 5) in [0, 1], world frame. The file's metadata (TorchScript:
    extra file mrpm.json; ONNX: metadata entry mrpm) gives shapes, units and frame. Before
    it is written, the file plays 1,000 states of an evaluate-style rollout of the run:
    TorchScript must give the run's actions exactly, onnxruntime within 1e-5. A run with
    the entity encoder is exported for other team sizes with --case."""
    from ..export import CheckFailed, check_target, export_team
    from ..runs.training import check_run_folder

    check_target(out, fmt)
    run = check_run_folder(run)
    setup_compute("cpu", threads or 1)
    try:
        summary = export_team(run, fmt, out, case)
    except CheckFailed as exc:
        typer.echo(f"mrpm: export failed, nothing written: {exc}", err=True)
        raise typer.Exit(1)
    if as_json:
        emit_json(summary)
    elif not quiet:
        typer.echo(yaml.safe_dump(summary, sort_keys=False).rstrip())


__all__ = ["export", "FORMATS"]
