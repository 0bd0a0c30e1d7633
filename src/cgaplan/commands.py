"""Registers the commands that live in their own modules."""

from __future__ import annotations


def register(app) -> None:
    from .bench_cli import register as register_bench
    from .batch_cli import register as register_batch

    register_bench(app)  # cgaplan bench (issue: speed)
    register_batch(app)  # cgaplan reproduce, cgaplan batch (issue: reproduce, pictures, Dask)
