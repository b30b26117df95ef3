"""Options shared by several commands, declared once."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from ..config import PRESETS_DIR, load_config  # noqa: F401  (load_config re-exported)
from ..device import resolve_device, set_threads
from ..runs.folder import json_text

Case = Annotated[Optional[str], typer.Option("--case", metavar="NvM", help="Team sizes NvM, e.g. 2v3 or 3v5 (overrides the preset's).")]
PRESET_NAMES = ", ".join(sorted(p.stem for p in PRESETS_DIR.glob("*.yaml")))
Preset = Annotated[Optional[str], typer.Option("--preset", metavar="NAME|PATH", help=f"Preset name in presets/ ({PRESET_NAMES}) or a path to a YAML file. Default: the case's preset if one exists, else 2v3.")]
Set = Annotated[Optional[list[str]], typer.Option("--set", metavar="SECTION.KEY=VALUE", help="Override one field, section.key=value (repeatable), e.g. --set scene.d_col=3.")]
Seed = Annotated[int, typer.Option("--seed", min=0, help="Evaluation seed; its episodes never overlap training episodes.")]
Device = Annotated[str, typer.Option("--device", metavar="DEVICE", help="cpu, cuda, cuda:N or auto.")]
Threads = Annotated[Optional[int], typer.Option("--threads", min=1, help="torch intra-op threads (default: torch's choice); an evaluation plays that many batches at once, one thread each.")]
Json = Annotated[bool, typer.Option("--json", help="Print one JSON object on stdout instead of a table.")]
Quiet = Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar and no progress lines.")]
Logger = Annotated[str, typer.Option("--logger", metavar="none|tensorboard", help="Also mirror metrics.h5 live: tensorboard writes every per-generation column to RUN/tensorboard/ against generations, env steps and wall-clock seconds (tensorboard --logdir runs/; pip install 'mrpm[tensorboard]'). metrics.h5 stays the record.")]
Out = Annotated[Optional[Path], typer.Option("--out", metavar="DIR", help="Run folder to write (default: $MRPM_RUNS_DIR or runs/, then a name from the arguments).")]


def setup_compute(device: str, threads: int | None):
    set_threads(threads)
    return resolve_device(device)


def emit_json(obj) -> None:
    typer.echo(json_text(obj))
