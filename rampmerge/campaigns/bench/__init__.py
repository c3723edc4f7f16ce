"""Benchmarks as a library: the timed workloads, their baselines measured in the same run, and the printed tables.

Each module here is one benchmark of ``experiments/bench/`` (the script parses its arguments and prints what its
module returns); :mod:`~rampmerge.campaigns.bench.timing` holds the timing they share.
"""
