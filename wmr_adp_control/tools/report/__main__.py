"""``python -m wmr_adp_control.tools.report``: the ``report`` command line."""
import sys

from wmr_adp_control.tools.report.cli import main

if __name__ == '__main__':
    sys.exit(main())
