"""``python -m diagrams run SCENARIO.yaml --out DIR``."""

import sys

from diagrams.cli import main

if __name__ == "__main__":  # importing it (the API docs walk every module) runs nothing
    sys.exit(main())
