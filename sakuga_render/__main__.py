"""``python -m sakuga_render``: the same command line as ``sakuga-render``."""

import sys

from .cli import main

sys.exit(main())
