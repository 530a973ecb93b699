"""The benchmarks, an importable package: run each as `python -m bench.NAME` from the repository
root (for example `python -m bench.quality`). Each prints how it was run; `bench/RESULTS.md`
collects the numbers with the machine and versions."""
