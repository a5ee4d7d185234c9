"""``dockrl hub …``: the versioned dataset hub from the command line.

Thin wrappers over :class:`dockrl.datasets.hub.store.Hub`; ``--hub DIR`` (or
``$DOCKRL_HUB``) picks the hub directory.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import click

from dockrl.commands.groups import OptionsAnywhereGroup
from dockrl.commands.progress_display import ProgressDisplay
from dockrl.datasets.hub.store import Hub, Revision
from dockrl.errors import HubCorruptError, HubError


def _hub(ctx: click.Context) -> Hub:
    hub = ctx.find_object(Hub)
    if hub is None:  # pragma: no cover - the group always sets it
        hub = Hub()
    return hub


def _size(n: int) -> str:
    """Human-readable bytes.

    >>> _size(512), _size(2048), _size(3 * 1024**2)
    ('512 B', '2.0 KiB', '3.0 MiB')
    """
    value = float(n)
    for unit in ("B", "KiB", "MiB", "GiB"):
        if value < 1024 or unit == "GiB":
            return f"{n} B" if unit == "B" else f"{value:.1f} {unit}"
        value /= 1024
    return f"{n} B"  # pragma: no cover


def _parse_params(pairs: tuple[str, ...]) -> dict[str, Any]:
    """``KEY=VALUE`` pairs; values are JSON when they parse, else strings.

    >>> _parse_params(("sigma=0.5", "name=dock", "bins=[1,2]"))
    {'sigma': 0.5, 'name': 'dock', 'bins': [1, 2]}
    """
    out: dict[str, Any] = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            msg = f"--param {pair!r}: expected KEY=VALUE"
            raise HubError(msg)
        try:
            out[key] = json.loads(value)
        except ValueError:
            out[key] = value
    return out


def _summary(rev: Revision, refs: list[str] | None = None) -> str:
    names = f" ({', '.join(refs)})" if refs else ""
    stage = f" [{rev.stage}]" if rev.stage else ""
    return f"{rev.short}{names} {rev.time[:19]}{stage} {rev.message}"


@click.group(name="hub", cls=OptionsAnywhereGroup)
@click.option(
    "--hub",
    "hub_dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="Hub directory (default: $DOCKRL_HUB, else ~/.cache/dockrl/hub).",
)
@click.option(
    "--lock-timeout",
    type=float,
    default=60.0,
    show_default=True,
    help="Seconds to wait for another writer.",
)
@click.pass_context
def group(ctx: click.Context, hub_dir: Path | None, lock_timeout: float) -> None:
    """Versioned, content-addressed LeRobot datasets: org/name[@branch|@tag|@revision]."""
    ctx.obj = Hub(hub_dir, lock_timeout=lock_timeout)


@group.command(name="commit")
@click.argument("src", type=click.Path(file_okay=False, path_type=Path))
@click.option("--repo", required=True, help="Repo org/name.")
@click.option("-m", "--message", required=True, help="Commit message.")
@click.option("--branch", default="main", show_default=True)
@click.option("--tag", "tags", multiple=True, help="Tag the new revision (repeatable).")
@click.option("--stage", default=None, help="Stage that produced the dataset (lineage).")
@click.option("--param", "params", multiple=True, help="Stage parameter KEY=VALUE (repeatable).")
@click.option("--allow-empty", is_flag=True, help="Commit even if nothing changed.")
@click.pass_context
def commit_cmd(
    ctx: click.Context,
    src: Path,
    repo: str,
    message: str,
    branch: str,
    tags: tuple[str, ...],
    stage: str | None,
    params: tuple[str, ...],
    allow_empty: bool,
) -> None:
    """Store the dataset directory SRC as a new revision of --repo."""
    parsed = _parse_params(params)  # a bad --param fails before any hashing starts
    hub = _hub(ctx)
    head = hub.branches(repo).get(branch)
    with ProgressDisplay(transient=False) as progress:  # the bar stays, as a record
        rev = hub.commit(
            repo,
            src,
            message=message,
            branch=branch,
            tags=tags,
            stage=stage,
            params=parsed,
            allow_empty=allow_empty,
            progress=progress,
        )
    verb = "unchanged, head is" if rev.id == head else "committed"
    click.echo(
        f"{verb} {rev.repo}@{rev.short} on {branch} ({len(rev.files)} files, {_size(rev.size)})"
    )
    click.echo(rev.id)


@group.command(name="ls")
@click.argument("repo", required=False)
@click.pass_context
def ls_cmd(ctx: click.Context, repo: str | None) -> None:
    """List repos (with their branches), or the branches and tags of REPO."""
    hub = _hub(ctx)
    if repo is None:
        for name in hub.repos():
            heads = ", ".join(f"{b}@{r[:12]}" for b, r in hub.branches(name).items())
            click.echo(f"{name}  {heads}")
        return
    hub.log(repo, limit=1)  # raises RevisionNotFoundError for an unknown repo
    for kind, refs in (("branch", hub.branches(repo)), ("tag", hub.tags(repo))):
        for name, rev_id in refs.items():
            click.echo(f"{kind:<6} {name:<24} {rev_id[:12]}")


@group.command(name="log")
@click.argument("ref")
@click.option("-n", "--limit", type=int, default=None, help="Show at most N revisions.")
@click.option("--json", "as_json", is_flag=True, help="One JSON object per line.")
@click.pass_context
def log_cmd(ctx: click.Context, ref: str, limit: int | None, as_json: bool) -> None:
    """Revisions reachable from REF (org/name: from every branch and tag), newest first."""
    hub = _hub(ctx)
    revs = hub.log(ref, limit=limit)
    refs = hub.refs_by_revision(revs[0].repo) if revs else {}
    for rev in revs:
        if as_json:
            click.echo(json.dumps({**rev.to_dict(), "refs": refs.get(rev.id, [])}))
        else:
            click.echo(_summary(rev, refs.get(rev.id)))


@group.command(name="show")
@click.argument("ref")
@click.option("--files", "with_files", is_flag=True, help="List every file.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
@click.pass_context
def show_cmd(ctx: click.Context, ref: str, with_files: bool, as_json: bool) -> None:
    """One revision: id, lineage (parents, stage, params, inputs) and files."""
    hub = _hub(ctx)
    rev = hub.show(ref)
    if as_json:
        click.echo(json.dumps(rev.to_dict(files=with_files), indent=2))
        return
    refs = hub.refs_by_revision(rev.repo).get(rev.id, [])
    click.echo(f"revision {rev.id}" + (f" ({', '.join(refs)})" if refs else ""))
    click.echo(f"repo     {rev.repo} (committed on {rev.branch})")
    click.echo(f"parents  {' '.join(p[:12] for p in rev.parents) or '-'}")
    click.echo(f"time     {rev.time}   dockrl {rev.dockrl_version}")
    click.echo(f"stage    {rev.stage or '-'}")
    click.echo(f"params   {json.dumps(rev.params, sort_keys=True)}")
    click.echo(f"inputs   {json.dumps(rev.inputs, sort_keys=True)}")
    click.echo(f"files    {len(rev.files)} ({_size(rev.size)})")
    click.echo(f"\n    {rev.message}")
    if with_files:
        click.echo("")
        for path, entry in rev.files.items():
            click.echo(f"{entry.sha256[:12]} {entry.size:>10} {path}")


def _fmt_delta(value: Any) -> str:
    if value is None:
        return "(shape changed)"
    if isinstance(value, list):
        return "[" + ", ".join(_fmt_delta(v) for v in value) + "]"
    return f"{value:+.4g}"


@group.command(name="diff")
@click.argument("a")
@click.argument("b")
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
@click.pass_context
def diff_cmd(ctx: click.Context, a: str, b: str, as_json: bool) -> None:
    """What changed from dataset A to B (hub refs or directories)."""
    d = _hub(ctx).diff(a, b)
    if as_json:
        click.echo(json.dumps(d.to_dict(), indent=2))
        return
    click.echo(f"--- {d.a}\n+++ {d.b}")
    click.echo(
        f"episodes {d.episodes[0]} -> {d.episodes[1]}   frames {d.frames[0]} -> {d.frames[1]}"
    )
    for label, eps in (
        ("added", d.episodes_added),
        ("removed", d.episodes_removed),
        ("changed", d.episodes_changed),
    ):
        if eps:
            click.echo(f"episodes {label}: {', '.join(map(str, eps))}")
    for label, files in (("+", d.files_added), ("-", d.files_removed), ("M", d.files_changed)):
        for path in files:
            click.echo(f"{label} {path}")
    for feature in d.features_added:
        click.echo(f"feature added: {feature}")
    for feature in d.features_removed:
        click.echo(f"feature removed: {feature}")
    for feature, stats in d.stats_delta.items():
        moved = {k: v for k, v in stats.items() if v is None or any(_nonzero(v))}
        if moved:
            parts = "  ".join(f"{k} {_fmt_delta(v)}" for k, v in moved.items())
            click.echo(f"stats {feature}: {parts}")
    for label, cov in (("a", d.coverage_a), ("b", d.coverage_b)):
        if cov is not None:
            frac = f" of {cov.n_states} = {cov.fraction:.2%}" if cov.fraction is not None else ""
            click.echo(f"coverage {label}: {cov.distinct} states{frac}")
    if d.coverage_delta is not None:
        click.echo(f"coverage delta: {d.coverage_delta:+.2%}")
    if d.new_states is not None:
        click.echo(f"new states in b: {d.new_states}")
    if d.identical:
        click.echo("identical")


def _nonzero(value: Any) -> Iterator[bool]:
    if isinstance(value, list):
        for v in value:
            yield from _nonzero(v)
    else:
        yield value != 0


@group.command(name="tag")
@click.argument("ref")
@click.argument("name")
@click.pass_context
def tag_cmd(ctx: click.Context, ref: str, name: str) -> None:
    """Tag the revision REF as NAME (tags never move)."""
    rev = _hub(ctx).tag(ref, name)
    click.echo(f"tagged {rev.repo}@{rev.short} as {name}")


@group.command(name="branch")
@click.argument("ref")
@click.argument("name")
@click.pass_context
def branch_cmd(ctx: click.Context, ref: str, name: str) -> None:
    """Create branch NAME at the revision REF."""
    rev = _hub(ctx).create_branch(ref, name)
    click.echo(f"branch {name} of {rev.repo} at {rev.short}")


@group.command(name="checkout")
@click.argument("ref")
@click.argument("dest", type=click.Path(path_type=Path))
@click.option("--link", is_flag=True, help="Hardlink read-only files instead of copying.")
@click.option("--overwrite", is_flag=True, help="Replace a non-empty DEST.")
@click.pass_context
def checkout_cmd(ctx: click.Context, ref: str, dest: Path, link: bool, overwrite: bool) -> None:
    """Write revision REF as a plain LeRobot v3.0 directory DEST.

    A non-empty DEST is refused unless --overwrite (which replaces it only
    once the checkout is complete).
    """
    hub = _hub(ctx)
    rev = hub.resolve(ref)
    out = hub.checkout(rev.spec, dest, link=link, overwrite=overwrite)
    click.echo(f"checked out {rev.repo}@{rev.short} to {out}")


@group.command(name="verify")
@click.argument("repo", required=False)
@click.pass_context
def verify_cmd(ctx: click.Context, repo: str | None) -> None:
    """Re-hash every revision and object (of REPO, or all); exit 1 naming what is corrupt."""
    with ProgressDisplay(transient=False) as progress:  # the bar stays, as a record
        report = _hub(ctx).verify(repo, progress=progress)
    for problem in report.problems:
        click.echo(problem)
    if report.temporaries_removed:
        click.echo(f"removed {report.temporaries_removed} stale temporary file(s) of dead writers")
    if not report.ok:
        msg = f"{len(report.problems)} problem(s); first: {report.problems[0]}"
        raise HubCorruptError(msg)
    click.echo(
        f"ok: {report.revisions} revisions, {report.objects} objects ({_size(report.bytes)})"
    )
    if report.unreachable_objects or report.unreachable_revisions:
        click.echo(
            f"unreachable: {report.unreachable_objects} objects and "
            f"{report.unreachable_revisions} revisions no branch or tag reaches; "
            f"'dockrl hub gc' would free {_size(report.unreachable_bytes)}"
            f" ({report.unreachable_bytes} B)"
        )


@group.command(name="gc")
@click.pass_context
def gc_cmd(ctx: click.Context) -> None:
    """Remove content unreachable from any branch or tag."""
    r = _hub(ctx).gc()
    click.echo(
        f"removed {r.objects_removed} objects, {r.revisions_removed} revisions, "
        f"{r.checkouts_removed} checkouts, {r.temporaries_removed} stale temporaries; "
        f"freed {_size(r.bytes_freed)} ({r.bytes_freed} B)"
    )


def _push_hf(hub: Hub, ref: str, repo_id: str | None) -> str:
    from dockrl.datasets.hub.remote import push

    result = push(hub, ref, repo_id=repo_id)
    return f"pushed {ref} to {result.url} (tags: {', '.join(result.tags)})"


def _pull_hf(hub: Hub, spec: str, repo_id: str | None) -> str:
    from dockrl.datasets.hub.remote import pull

    rev = pull(hub, spec, repo_id=repo_id)
    return f"pulled into {rev.repo}@{rev.short}\n{rev.id}"


#: remote name -> (push, pull)
REMOTES: dict[
    str, tuple[Callable[[Hub, str, str | None], str], Callable[[Hub, str, str | None], str]]
] = {
    "hf": (_push_hf, _pull_hf),
}


@group.command(name="push")
@click.argument("ref")
@click.option("--remote", type=click.Choice(sorted(REMOTES)), default="hf", show_default=True)
@click.option(
    "--repo-id", default=None, help="Remote repo USER/NAME (default: the local org/name)."
)
@click.pass_context
def push_cmd(ctx: click.Context, ref: str, remote: str, repo_id: str | None) -> None:
    """Upload revision REF to a remote (tagged with its revision id)."""
    click.echo(REMOTES[remote][0](_hub(ctx), ref, repo_id))


@group.command(name="pull")
@click.argument("spec")
@click.option("--remote", type=click.Choice(sorted(REMOTES)), default="hf", show_default=True)
@click.option(
    "--repo-id", default=None, help="Remote repo USER/NAME (default: the local org/name)."
)
@click.pass_context
def pull_cmd(ctx: click.Context, spec: str, remote: str, repo_id: str | None) -> None:
    """Download org/name[@rev] from a remote and commit it locally."""
    click.echo(REMOTES[remote][1](_hub(ctx), spec, repo_id))
