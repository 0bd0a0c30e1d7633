"""Registers the commands that live in their own modules."""

from __future__ import annotations


def register(app) -> None:
    from cgaplan.cli.bench import register as register_bench
    from cgaplan.cli.batch import register as register_batch

    register_bench(app)  # cgaplan bench (issue: speed)
    register_batch(app)  # cgaplan reproduce, cgaplan batch (issue: reproduce, pictures, Dask)
