"""``python -m cpsph``: the ``cpsph`` command (:mod:`cpsph.tools.cli`)."""

import sys

from .tools.cli import main

sys.exit(main())
