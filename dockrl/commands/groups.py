"""Command groups whose own options may also come after the subcommand.

``dockrl hub commit DIR --repo r --hub H`` means the same as ``dockrl hub
--hub H commit DIR --repo r``: :class:`OptionsAnywhereGroup` moves the
group's options that follow the subcommand in front of it before click
parses (unless the subcommand has an option of the same name, which then
wins; nothing after ``--`` moves). Every group with options uses it.
"""

from __future__ import annotations

import click


def _option_names(params: list[click.Parameter]) -> dict[str, bool]:
    """Option spelling -> whether it takes a value."""
    names: dict[str, bool] = {}
    for p in params:
        if isinstance(p, click.Option):
            for name in (*p.opts, *p.secondary_opts):
                names[name] = not (p.is_flag or p.count)
    return names


class OptionsAnywhereGroup(click.Group):
    """A click group that accepts its options after the subcommand as well.

    Each subcommand's ``--help`` ends with the group's options it also takes.
    """

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        cmd = super().get_command(ctx, cmd_name)
        own = [p for p in self.params if isinstance(p, click.Option)]
        if cmd is not None and own and not getattr(cmd, "_group_options_noted", False):
            names = ", ".join(p.opts[0] + ("" if p.is_flag else f" {p.make_metavar(ctx)}")
                              for p in own)  # fmt: skip
            note = f"Also takes the options of 'dockrl {self.name}': {names}."
            cmd.epilog = f"{cmd.epilog}\n\n{note}" if cmd.epilog else note
            cmd._group_options_noted = True  # type: ignore[attr-defined]
        return cmd

    def parse_args(self, ctx: click.Context, args: list[str]) -> list[str]:
        return super().parse_args(ctx, self.hoist(ctx, list(args)))

    def hoist(self, ctx: click.Context, args: list[str]) -> list[str]:
        """``args`` with the group's options moved in front of the subcommand.

        >>> @click.group(cls=OptionsAnywhereGroup)
        ... @click.option("--hub")
        ... def g(hub): pass
        >>> @g.command()
        ... @click.argument("x")
        ... def log(x): pass
        >>> g.hoist(click.Context(g), ["log", "a", "--hub", "H"])
        ['--hub', 'H', 'log', 'a']
        """
        own = _option_names(self.params)  # not --help: that one belongs to the subcommand
        i = 0
        while i < len(args):  # skip the group's options already in front
            tok = args[i]
            if tok == "--" or not tok.startswith("-"):
                break
            name = tok.split("=", 1)[0]
            i += 2 if own.get(name) and "=" not in tok else 1
        if i >= len(args) or args[i] == "--":
            return args
        sub = self.get_command(ctx, args[i])
        theirs = set(_option_names(sub.params)) if sub is not None else set()
        moved: list[str] = []
        kept: list[str] = []
        rest = args[i + 1 :]
        j = 0
        while j < len(rest):
            tok = rest[j]
            if tok == "--":
                kept += rest[j:]
                break
            name = tok.split("=", 1)[0]
            if name in own and name not in theirs:
                width = 2 if own[name] and "=" not in tok else 1
                moved += rest[j : j + width]
                j += width
                continue
            kept.append(tok)
            j += 1
        return [*args[:i], *moved, args[i], *kept]
