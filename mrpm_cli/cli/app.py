"""The `mrpm` application: registers the commands, turns bad input into exit code 2 and
a failed write into exit code 1, each one line.

This module imports nothing heavy at its top, so that a Ctrl-C while the tool is still
starting (importing torch takes seconds) is caught like one during a command: one line,
exit code 130, no traceback.
"""

from __future__ import annotations

import sys


def build_app():
    """The typer application with every command."""
    import typer

    from .diagnose import diagnose_app
    from .evaluate import evaluate
    from .export import export
    from .figures import plot, replay
    from .sweep import ablate, compare
    from .train import train
    from .tune import tune
    from .validate import validate_intruders

    app = typer.Typer(
        name="mrpm", no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False,
        rich_markup_mode=None,
        help="Multi-agent region protection: the MRPE scene, scripted defenders, and the MRPM "
             "learners of the paper (DE + MADDPG with elite selection).")
    app.command("train", short_help="Train defenders (mrpm, mrpm-we, maddpg, de, mappo, ippo, dagger) into a resumable run folder.")(train)
    app.command("evaluate", short_help="Success rate and outcomes of a trained run or scripted defenders over N held-out episodes.")(evaluate)
    app.command("compare", short_help="MRPM-I sweep: methods x seeds x cases, then Table 4 and learning curves.")(compare)
    app.command("ablate", short_help="MRPM-II sweep: reward variants x seeds, then the table and learning curves.")(ablate)
    app.command("validate-intruders", short_help="The paper's Fig. 3: do intruders reach the region against weak defenders?")(validate_intruders)
    app.command("plot", short_help="Learning curves of runs or sweeps (paper Figs. 4-7) as a PNG.")(plot)
    app.command("replay", short_help="Draw one evaluation episode's trajectories (paper Figs. 8-9), optionally a GIF.")(replay)
    app.command("tune", short_help="Hyperparameter search with Optuna (TPE, median pruner); each trial a run folder, best settings as a preset.")(tune)
    app.command("export", short_help="Write a run's best team as a TorchScript or ONNX file that flies from the observation alone.")(export)
    app.add_typer(diagnose_app, name="diagnose", short_help="Diagnostics: how trained runs and scripted defenders fail (failures).")

    def _version(value: bool) -> None:
        if value:
            from ..runs.folder import package_version

            typer.echo(f"mrpm {package_version()}")
            raise typer.Exit()

    @app.callback()
    def _root(version: bool = typer.Option(False, "--version", callback=_version,
                                           is_eager=True, help="Print the version and exit.")
              ) -> None:
        """Multi-agent region protection experiments."""

    return app


def _error(message: str, code: int = 2) -> int:
    from ..errors import one_line

    print(f"mrpm: error: {one_line(message)}", file=sys.stderr)
    return code


def _out_of_memory(exc: BaseException) -> bool:
    return isinstance(exc, MemoryError) or type(exc).__name__ == "OutOfMemoryError" or (
        isinstance(exc, RuntimeError) and "can't allocate memory" in str(exc))


def main(argv: list[str] | None = None) -> int:
    """Entry point: user errors print one line on stderr and exit 2; Ctrl-C exits 130,
    SIGTERM 143 (training stops at the end of its generation, checkpointed)."""
    import signal

    from ..stopping import EXIT_CODE, Stopped, stop_on_sigterm

    stop_on_sigterm()
    # A file-size limit (ulimit -f) kills a process by SIGXFSZ unless it is ignored; then
    # the write fails with EFBIG instead, and that is one line like any failed write.
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    try:
        return _main(argv)
    except KeyboardInterrupt:
        print("mrpm: aborted", file=sys.stderr)
        return 130
    except Stopped as exc:
        print(f"mrpm: {exc}", file=sys.stderr)
        return EXIT_CODE


def _main(argv: list[str] | None) -> int:
    import typer

    from ..errors import ConfigError, WriteError

    command = typer.main.get_command(build_app())
    try:
        result = command.main(args=argv, prog_name="mrpm", standalone_mode=False)
    except ConfigError as exc:
        return _error(str(exc))
    except WriteError as exc:  # a write failed under way: what it replaces is intact
        return _error(str(exc), 1)
    except typer.Exit as exc:
        return exc.exit_code
    except typer.Abort:
        print("mrpm: aborted", file=sys.stderr)
        return 130
    except typer.TyperException as exc:  # usage errors: unknown option, bad value, ...
        if type(exc).__name__ == "NoArgsIsHelpError":
            print(exc.format_message(), file=sys.stderr)
            return 2
        return _error(" ".join(exc.format_message().split()))
    except BrokenPipeError:  # stdout closed early (| head): nothing more to say
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except OSError as exc:  # a file-system error no check foresaw: still one line
        where = f" ({exc.filename})" if exc.filename else ""
        return _error(f"{exc.strerror or exc}{where}")
    except (MemoryError, RuntimeError) as exc:
        if not _out_of_memory(exc):
            raise
        return _error("out of memory: lower eval.batch_size, maddpg.buffer_size, "
                      "de.population or the team sizes")
    if result == 130:  # typer turns a Ctrl-C during a command into a silent Exit(130)
        print("mrpm: aborted", file=sys.stderr)
    return result if isinstance(result, int) else 0


def run() -> None:
    """Console-script entry point."""
    sys.exit(main())
