"""Group options after the subcommand (dockrl.commands.groups), for every group."""

from __future__ import annotations

from pathlib import Path

import click
from click.testing import CliRunner

from dockrl.cli import SUBCOMMANDS, app
from dockrl.commands.groups import OptionsAnywhereGroup
from dockrl.datasets.hub.store import Hub
from tests.viewer.support import rich_dataset


def _groups() -> dict[str, click.Group]:
    out = {}
    for name in SUBCOMMANDS:
        cmd = app.get_command(click.Context(app), name)
        if isinstance(cmd, click.Group):
            out[name] = cmd
    return out


def test_every_group_option_is_accepted_after_every_subcommand() -> None:
    groups = _groups()
    assert {"hub", "reproduce"} <= set(groups)
    checked = 0
    for name, group in groups.items():
        assert isinstance(group, OptionsAnywhereGroup), name
        options = [p for p in group.params if isinstance(p, click.Option) and p.name != "help"]
        for sub in group.list_commands(click.Context(group)):
            for opt in options:
                value = [] if opt.is_flag else ["1"]
                args = [name, sub, opt.opts[0], *value, "--help"]
                res = CliRunner().invoke(app, args, prog_name="dockrl")
                assert res.exit_code == 0, (args, res.output)
                assert f"Usage: dockrl {name} {sub} " in res.output  # the subcommand's help
                assert f"Also takes the options of 'dockrl {name}'" in res.output
                checked += 1
    assert checked >= 2 * 10  # hub: --hub and --lock-timeout after each of its commands


def test_hub_commit_with_hub_after_the_subcommand(tmp_path: Path) -> None:
    root = rich_dataset(tmp_path / "ds")
    hub_dir = tmp_path / "hub"
    args = ["hub", "commit", str(root), "--repo", "lab/x", "-m", "first", "--hub", str(hub_dir)]
    res = CliRunner().invoke(app, [*args, "--lock-timeout=5"])
    assert res.exit_code == 0, res.output
    assert [r.message for r in Hub(hub_dir).log("lab/x")] == ["first"]
    res = CliRunner().invoke(app, ["hub", "log", "lab/x", "--hub", str(hub_dir)])
    assert res.exit_code == 0 and "first" in res.output


def test_a_subcommand_option_of_the_same_name_wins_and_dashdash_stops() -> None:
    seen: dict[str, object] = {}

    @click.group(cls=OptionsAnywhereGroup)
    @click.option("--hub")
    @click.option("--verbose", is_flag=True)
    def g(hub: str | None, verbose: bool) -> None:
        seen["group"] = (hub, verbose)

    @g.command()
    @click.option("--hub")
    @click.argument("rest", nargs=-1)
    def own(hub: str | None, rest: tuple[str, ...]) -> None:
        seen["own"] = (hub, rest)

    @g.command()
    @click.argument("rest", nargs=-1)
    def plain(rest: tuple[str, ...]) -> None:
        seen["plain"] = rest

    assert CliRunner().invoke(g, ["own", "--hub", "S"]).exit_code == 0
    assert seen == {"group": (None, False), "own": ("S", ())}
    res = CliRunner().invoke(g, ["plain", "a", "--verbose", "--", "--hub", "x"])
    assert res.exit_code == 0, res.output
    assert seen["group"] == (None, True) and seen["plain"] == ("a", "--hub", "x")
