"""The `mrpm` application: registers the commands and turns bad input into exit code 2."""

from __future__ import annotations

import sys

import typer

from ..config import ConfigError
from .diagnose import diagnose_app
from .evaluate import evaluate
from .figures import plot, replay
from .sweep import ablate, compare
from .train import train
from .validate import validate_intruders

app = typer.Typer(
    name="mrpm", no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False,
    rich_markup_mode=None,
    help="Multi-agent region protection: the MRPE scene, scripted defenders, and the MRPM "
         "learners of the paper (DE + MADDPG with elite selection).")
app.command("train", short_help="Train defenders (mrpm, mrpm-we, maddpg, de) into a resumable run folder.")(train)
app.command("evaluate", short_help="Success rate and outcomes of a trained run or scripted defenders over N held-out episodes.")(evaluate)
app.command("compare", short_help="MRPM-I sweep: methods x seeds x cases, then Table 4 and learning curves.")(compare)
app.command("ablate", short_help="MRPM-II sweep: reward variants x seeds, then the table and learning curves.")(ablate)
app.command("validate-intruders", short_help="The paper's Fig. 3: do intruders reach the region against weak defenders?")(validate_intruders)
app.command("plot", short_help="Learning curves of runs or sweeps (paper Figs. 4-7) as a PNG.")(plot)
app.command("replay", short_help="Draw one evaluation episode's trajectories (paper Figs. 8-9), optionally a GIF.")(replay)
app.add_typer(diagnose_app, name="diagnose", short_help="Diagnostics: how trained runs and scripted defenders fail (failures).")


def _version(value: bool) -> None:
    if value:
        from ..runs.folder import package_version

        typer.echo(f"mrpm {package_version()}")
        raise typer.Exit()


@app.callback()
def _root(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                       help="Print the version and exit.")) -> None:
    """Multi-agent region protection experiments."""


def main(argv: list[str] | None = None) -> int:
    """Entry point: user errors print one line on stderr and exit 2."""
    command = typer.main.get_command(app)
    try:
        result = command.main(args=argv, prog_name="mrpm", standalone_mode=False)
    except ConfigError as exc:
        print(f"mrpm: error: {exc}", file=sys.stderr)
        return 2
    except typer.Exit as exc:
        return exc.exit_code
    except (typer.Abort, KeyboardInterrupt):
        print("mrpm: aborted", file=sys.stderr)
        return 130
    except typer.TyperException as exc:  # usage errors: unknown option, bad value, ...
        if type(exc).__name__ == "NoArgsIsHelpError":
            print(exc.format_message(), file=sys.stderr)
            return 2
        message = " ".join(exc.format_message().split())
        print(f"mrpm: error: {message}", file=sys.stderr)
        return 2
    return result if isinstance(result, int) else 0


def run() -> None:
    """Console-script entry point."""
    sys.exit(main())
