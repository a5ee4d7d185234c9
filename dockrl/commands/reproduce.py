"""``dockrl reproduce table1|table2|table3``: the paper's tables, measured."""

from __future__ import annotations

import importlib

import click

from dockrl.commands.groups import OptionsAnywhereGroup

#: table -> (module under dockrl.commands, attribute, help)
TABLES: dict[str, tuple[str, str, str]] = {
    "table1": ("reproduce_table1", "command", "Grid world, single vs Gaussian (paper Table 1)."),
    "table2": ("reproduce_docking", "table2_command", "Backward docking (paper Table 2)."),
    "table3": ("reproduce_docking", "table3_command", "Forward docking (paper Table 3)."),
}


class _TablesGroup(OptionsAnywhereGroup):
    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(TABLES)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        entry = TABLES.get(cmd_name)
        if entry is None:
            return None
        module = importlib.import_module(f"dockrl.commands.{entry[0]}")
        command = getattr(module, entry[1])
        return command if isinstance(command, click.Command) else None

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        with formatter.section("Tables"):
            formatter.write_dl([(name, TABLES[name][2]) for name in self.list_commands(ctx)])


@click.group(name="reproduce", cls=_TablesGroup)
def group() -> None:
    """Reproduce the paper's tables and print them beside the measured ones."""
