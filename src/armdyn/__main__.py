"""``python -m armdyn``: the same as the ``armdyn`` command."""

import sys

from armdyn.cli import main

sys.exit(main())
