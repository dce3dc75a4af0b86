"""
``sweep``: Monte Carlo robustness runs of the offline closed loop (DESIGN 21).

    sweep --config FILE --runs N --duration S --seed K [--methods M ...] [--plant ENGINE]
          [--jobs J] [--scheduler ADDRESS] --out DIR

Each run index draws the parameters the sweep file ranges over (from the seed and the index
alone); every method simulates that draw, on the analytic plant or (``--plant mujoco``) the
MuJoCo one, with the draws the file gives that plant. Writes ``DIR/sweep.json`` (the runs and the
per-method summary), ``DIR/sweep.md`` (the table) and the figures ``DIR/error_cdf.png`` and
``DIR/error_vs_params.png``, once every run is done.
"""
