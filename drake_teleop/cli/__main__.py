"""``python -m drake_teleop.cli``: the ``drake-teleop`` command."""

import sys

from drake_teleop.cli.main import main

sys.exit(main())
