"""The benchmarks of crawler_ros: each prints ratios against baselines measured in the same
run. Run them from the repository root as modules, e.g. ``python -m bench.solver``."""
