"""The ``exo-hri-bench`` command line."""

from __future__ import annotations

import logging
import sys

import click


@click.group()
@click.option("-v", "--verbose", is_flag=True, help="Log progress messages.")
def main(verbose: bool) -> None:
    """exo-hri-bench: personalizing exoskeleton gait with iCPGs and RL."""
    logging.basicConfig(level=logging.INFO if verbose else logging.WARNING, format="%(levelname)s %(message)s")


@main.command()
@click.option("--scenario", type=click.Choice(["weak", "strong"]), required=True)
@click.option("--out", "out_dir", type=click.Path(file_okay=False), required=True, help="Output folder.")
@click.option("--trials", type=click.IntRange(min=1), default=30, show_default=True)
@click.option("--seed", type=int, default=10, show_default=True, help="The paper's seed is 10.")
@click.option("--train-steps", type=click.IntRange(min=1), default=None,
              help="Override the paper's 5 training episodes (1500 steps), e.g. for a smoke run.")
@click.option("--no-progress", is_flag=True, help="Hide progress bars.")
@click.option("--no-plots", is_flag=True, help="Skip the PNG figures.")
def reproduce(scenario, out_dir, trials, seed, train_steps, no_progress, no_plots) -> None:
    """Train TD3 and compare it with the ACPG on the paper's reduced scenario."""
    from exo_hri_bench.reproduce import format_summary
    from exo_hri_bench.reproduce import reproduce as run

    results = run(scenario, out_dir, trials=trials, seed=seed, train_steps=train_steps,
                  progress=not no_progress, plots=not no_plots)
    click.echo(format_summary(results))
    click.echo(f"wrote {out_dir}/results.json")


def _fail(msg: str) -> None:
    click.echo(f"error: {msg}", err=True)
    sys.exit(2)


if __name__ == "__main__":  # pragma: no cover
    main()
