"""``python -m wmr_adp_control.tools.demo``: the ``demo`` command (:func:`.cli.main`)."""
import sys

from wmr_adp_control.tools.demo.cli import main

if __name__ == '__main__':
    sys.exit(main())
