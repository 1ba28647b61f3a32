"""``python -m aomj``: the ``aomj`` command line (:mod:`aomj.cli`)."""

import sys

from aomj.cli import main

sys.exit(main())
