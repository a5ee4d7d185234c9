"""The ``dockrl`` command line: one subcommand per pipeline stage.

Subcommands live in ``dockrl.commands.<module>`` and are imported
only when invoked, so ``dockrl --help`` stays fast (pybullet, OpenCV and
PyAV are not loaded for it). Every :class:`~dockrl.errors.DockrlError` is
printed as one line on stderr with exit code 1, a usage error (unknown option,
bad value) as one line with exit code 2; a Ctrl-C exits with 130.
"""

from __future__ import annotations

import importlib
import sys
from typing import Any

import click

from dockrl import __version__
from dockrl.errors import DockrlError

#: name -> (module under dockrl.commands, attribute, one-line help).
#: Register a new stage here; its module defines a click command or group.
SUBCOMMANDS: dict[str, tuple[str, str, str]] = {
    "ingest": ("ingest", "command", "MCAP / ROS 1 / ROS 2 bag recordings -> LeRobot v3.0."),
    "inspect": ("inspect", "command", "Topics, types, counts and rates of recordings."),
    "discretize": ("discretize", "command", "Add discrete state/action columns by a spec."),
    "augment": ("augment", "command", "Mirror / perception-noise augmentation with provenance."),
    "coverage": ("discretize", "coverage_command", "State-space coverage report of a dataset."),
    "merge": ("merge", "command", "Merge datasets of the same features into one (no re-encode)."),
    "verify": ("verify", "command", "Check a dataset's files against their recorded sha256."),
    "view": ("view", "command", "A static viewer (one index.html) of a dataset's episodes."),
    "train": ("train", "command", "Train supervised SARSA by replaying demonstrations."),
    "evaluate": ("evaluate", "command", "Evaluate a policy in simulation."),
    "teleop-sim": ("teleop", "command", "Record simulated tele-operated demos as MCAP."),
    "reproduce": ("reproduce", "group", "Reproduce the paper's Tables 1-3."),
    "hub": ("hub", "group", "Versioned dataset hub: log, show, diff, tag, checkout, ..."),
    "refine": ("refine", "command", "Incremental refinement loop with retrain report."),
    "run": ("run", "command", "Run a declarative pipeline (TOML) with caching."),
    "demo": ("demo", "command", "The whole pipeline on the built-in simulator."),
    "sweep": ("sweep", "command", "A grid of experiments (local pool or Ray), cached cells."),
}


class LazyGroup(click.Group):
    """A click group that imports a subcommand's module on first use."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(SUBCOMMANDS)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        entry = SUBCOMMANDS.get(cmd_name)
        if entry is None:
            return None
        module_name, attr, _ = entry
        try:
            module = importlib.import_module(f"dockrl.commands.{module_name}")
        except ModuleNotFoundError as err:
            if err.name != f"dockrl.commands.{module_name}":
                raise
            return _unavailable(cmd_name)
        command = getattr(module, attr)
        if not isinstance(command, click.Command):  # pragma: no cover - programming error
            msg = f"dockrl.commands.{module_name}.{attr} is not a click command"
            raise TypeError(msg)
        return command

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        # Short help from the table, so listing commands imports nothing heavy.
        rows = [(name, SUBCOMMANDS[name][2]) for name in self.list_commands(ctx)]
        with formatter.section("Commands"):
            formatter.write_dl(rows)


def _unavailable(name: str) -> click.Command:
    @click.command(name=name, help="(not available in this build)")
    def _cmd() -> None:
        msg = f"dockrl {name} is not available in this build"
        raise DockrlError(msg)

    return _cmd


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="dockrl")
def app() -> None:
    """dockrl: learn precise docking from a few tele-operated demonstrations.

    Stages: ingest -> discretize -> augment -> train -> evaluate -> refine.
    `dockrl demo` runs them all on the built-in simulator.
    """


def main(argv: list[str] | None = None) -> Any:
    """Entry point of the console script; returns the process exit code."""
    try:
        return app.main(args=argv, prog_name="dockrl", standalone_mode=False)
    except DockrlError as err:  # temporaries are gone by now: named as their targets
        from dockrl.io.oserrors import shown_path

        click.echo(f"dockrl: error: {shown_path(str(err))}", err=True)
        sys.exit(1)
    except OSError as err:  # disk full, name too long, permissions: one line, not a traceback
        from dockrl.io.oserrors import os_error_line

        click.echo(f"dockrl: error: {os_error_line(err)}", err=True)
        sys.exit(1)
    except click.exceptions.Abort:
        click.echo("dockrl: aborted", err=True)
        sys.exit(130)
    except KeyboardInterrupt:
        click.echo("dockrl: interrupted", err=True)
        sys.exit(130)
    except click.UsageError as err:
        # one line, like every other error: what is wrong and where the help is
        where = err.ctx.command_path if err.ctx is not None else "dockrl"
        click.echo(f"{where}: error: {err.format_message()} (see '{where} --help')", err=True)
        sys.exit(err.exit_code)
    except click.ClickException as err:
        click.echo(f"dockrl: error: {err.format_message()}", err=True)
        sys.exit(err.exit_code)
    except click.exceptions.Exit as err:
        sys.exit(err.exit_code)


if __name__ == "__main__":  # pragma: no cover
    main()
