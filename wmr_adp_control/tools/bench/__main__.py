"""``python -m wmr_adp_control.tools.bench``: the ``bench`` command (:func:`.cli.main`)."""
import sys

from wmr_adp_control.tools.bench.cli import main

if __name__ == '__main__':
    sys.exit(main())
