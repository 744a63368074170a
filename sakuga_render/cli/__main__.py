"""``python -m sakuga_render.cli``: the ``sakuga-render`` command."""

import sys

from . import main

sys.exit(main())
