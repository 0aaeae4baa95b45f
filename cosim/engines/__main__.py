"""The child process of an isolated engine run: ``python -m cosim.engines ENGINE JSON_KWARGS OUT.npz``."""
import sys

from cosim.engines.child_process import _main

sys.exit(_main(sys.argv[1:]))
