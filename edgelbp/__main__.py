"""``python -m edgelbp``: the ``edgelbp`` command (see :mod:`edgelbp.cli`)."""

import sys

from edgelbp.cli import main

if __name__ == "__main__":
    sys.exit(main())
