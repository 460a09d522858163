"""Benchmarks: every figure against a baseline measured in the same run.

Run them as modules from the repository root, e.g. ``python -m bench.node``; ``make bench``
runs the main ones. Each takes ``--smoke``: the same measurements, seconds long and tiny,
which ``test/test_benches.py`` runs and checks figure by figure. A benchmark that cannot
measure something stops with exit 1 and one line saying what (``bench.measure``); it never
prints 0 or nan as a result.
"""
