"""unitsel's benchmark harness: objective quality against held-out recordings and speed
against measured floors (DESIGN.md §8, §9).

Run from the repository root::

    python -m benchmarks --quick          # ~3 minutes on 2 cores: subsets, results/ written
    python -m benchmarks                  # the full protocol (under 30 minutes)
    python -m benchmarks --tiny -o DIR    # a minute or so: what the test suite runs

Modules: :mod:`benchmarks.metrics` (the metric functions), :mod:`benchmarks.quality` (the
held-out protocol and the α sweep), :mod:`benchmarks.baselines` (the methods compared),
:mod:`benchmarks.measuring` (tracking and comparing recordings and renderings),
:mod:`benchmarks.speed` (the speed suite, built on the stand-alone ``bench_*.py`` scripts),
:mod:`benchmarks.report` (tables, figures, JSON).
"""
