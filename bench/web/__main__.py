"""``python -m bench.web``: the study app's reliability benchmark (:func:`bench.web.cli.main`)."""

import sys

from bench.web.cli import main

sys.exit(main())
