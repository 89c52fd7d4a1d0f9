"""A hostile plugin for the tests: it ends the process while being imported."""
import sys

sys.exit(0)
