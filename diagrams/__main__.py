"""``python -m diagrams run SCENARIO.yaml --out DIR``."""

import sys

from diagrams.cli import main

sys.exit(main())
