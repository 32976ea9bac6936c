"""``python -m drivers.cli`` is ``baldwin``."""

import sys

from . import main

sys.exit(main())
