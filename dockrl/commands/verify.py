"""``dockrl verify``: is every file of a dataset as it was written?"""

from __future__ import annotations

from pathlib import Path

import click


@click.command(name="verify")
@click.argument("dataset", type=click.Path(path_type=Path))
def command(dataset: Path) -> None:
    """Check DATASET's files against the sizes and sha256 recorded when it was written.

    Also reads every data parquet file back with its page checksums and the
    reader's consistency checks. One line on success; on the first problem
    one line naming the file and exit code 1. A dataset without recorded
    hashes (lerobot-written, older dockrl) is checked as far as possible,
    and the line says what was not.
    """
    from dockrl.datasets.lerobot.verify import verify_dataset

    click.echo(verify_dataset(dataset).summary())
