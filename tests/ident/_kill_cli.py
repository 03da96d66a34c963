"""Run by test_resume.py: the CLI in a subprocess that is SIGKILLed mid-run."""

import sys

from hydrolab.cli import main

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
