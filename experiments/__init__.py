"""Named experiments and their runner: ``python -m experiments.run NAME [--section.field value ...]``."""
