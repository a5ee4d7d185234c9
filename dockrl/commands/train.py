"""``dockrl train``: supervised SARSA on a discretized dataset -> policy directory."""

from __future__ import annotations

from pathlib import Path

import click

from dockrl.commands import choices
from dockrl.datasets.hub.store import resolve_dataset
from dockrl.pipeline.stages.train import TrainConfig

D = TrainConfig()  # the defaults (one place: the config dataclass)


@click.command(name="train")
@click.argument("dataset", type=click.Path(path_type=Path))
@click.option("--out", required=True, type=click.Path(path_type=Path), help="Policy directory.")
@click.option(
    "--algorithm",
    type=click.Choice(choices.ALGORITHM_CHOICES),
    default=D.algorithm,
    show_default=True,
)
@click.option(
    "--activation",
    type=click.Choice(choices.ACTIVATION_CHOICES),
    default=D.activation,
    show_default=True,
)
@click.option(
    "--sigma", default=str(D.sigma), show_default=True, help="Cells; one value or one per variable."
)
@click.option("--radius", default=D.radius, show_default=True, type=float, help="Kernel cut, in σ.")
@click.option("--trials", default=D.trials, show_default=True, type=click.IntRange(min=0))
@click.option("--order", type=choices.order_choice(), default=D.order, show_default=True)
@click.option("--seed", default=D.seed, type=int, help="Seed of the shuffled order.")
@click.option("--gamma", default=D.gamma, show_default=True, type=float)
@click.option("--epsilon", default=D.epsilon, show_default=True, type=float)
@click.option("--beta", default=D.beta, show_default=True, type=float)
@click.option(
    "--lambda", "lam", default=D.lam, show_default=True, type=float, help="SARSA(λ) trace."
)
@click.option("--exclude-augmented", is_flag=True, help="Train on the original episodes only.")
@click.option("--overwrite", is_flag=True, help="Replace an existing policy directory at --out.")
def command(
    dataset: Path,
    out: Path,
    algorithm: str,
    activation: str,
    sigma: str,
    radius: float,
    trials: int,
    order: str,
    seed: int | None,
    gamma: float,
    epsilon: float,
    beta: float,
    lam: float,
    exclude_augmented: bool,
    overwrite: bool,
) -> None:
    """Train a policy by replaying the demonstrations of DATASET (a discretized dataset)."""
    dataset = resolve_dataset(dataset)  # a directory or a hub ref org/name[@rev]
    from dockrl.commands.parsing import parse_sigma
    from dockrl.commands.progress_display import ProgressDisplay
    from dockrl.pipeline.stages.train import train_policy

    cfg = TrainConfig(
        algorithm=algorithm, activation=activation, sigma=parse_sigma(sigma), radius=radius,
        trials=trials, order=order, seed=seed, gamma=gamma, epsilon=epsilon, beta=beta, lam=lam,
        exclude_augmented=exclude_augmented,
    )  # fmt: skip
    with ProgressDisplay() as progress:
        result = train_policy(dataset, out, cfg, progress=progress, overwrite=overwrite)
    click.echo(
        f"policy: {result.output} ({result.policy.algorithm}, {activation} activation, "
        f"{trials} trials over {result.episodes} episodes / {result.frames} frames)"
    )
    if result.fields_png is not None:
        click.echo(f"receptive field: {result.fields_png}")
