"""Performance benchmarks of shell-adhesion. Run ``python -m benchmarks --out DIR``
or ``shell-adhesion bench [--quick] --out DIR``; see :mod:`benchmarks.suite` and
docs/performance.md."""
