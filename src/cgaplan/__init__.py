"""cgaplan: collision-free Cartesian path planning with a continuous genetic algorithm."""

__version__ = "0.1.0"
