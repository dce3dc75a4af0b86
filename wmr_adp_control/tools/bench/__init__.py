"""
``bench``: accuracy, compute, offline-simulation and ROS benchmarks (DESIGN 11).

    bench [--out DIR] accuracy [--scenarios GLOB] [--methods M ...] [--duration S]
                               [--plants analytic mujoco] [--jobs N]
    bench [--out DIR] compute  [--steps N] [--config FILE]
    bench [--out DIR] sim      [--duration S] [--rates HZ ...]
    bench [--out DIR] sensors  [--duration S] [--jobs N]
    bench [--out DIR] friction [--duration S] [--methods M ...] [--mus MU ...] [--quick]
                               [--jobs N]
    bench [--out DIR] ros      [--duration S] [--realtime-duration S] [--pings N]
    bench [--out DIR] all      (every one above with its defaults; also ``bench`` alone)

Each subcommand prints its tables and writes ``DIR/<name>.md`` and ``DIR/<name>.json``
(default DIR: docs/bench). Timing on a shared machine is noisy: the figures and their
ratios are measured in one run and reported as they are; nothing here asserts on time.
"""
