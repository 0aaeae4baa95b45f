"""What both the FMUs' build (``fmus/build.py``, ``build_fmus.py``) and the
co-simulation (``cosim``) use, below both: the project's errors
(:mod:`~quadpayload_util.errors`), files written whole and output folders
checked before any work (:mod:`~quadpayload_util.files`), archives checked
before anything unpacks them (:mod:`~quadpayload_util.archives`), Ctrl-C
held where FMUs run (:mod:`~quadpayload_util.interrupt`), the build folder
(:mod:`~quadpayload_util.locations`) and the start of every command
(:mod:`~quadpayload_util.entry`).

A package of its own rather than modules of ``fmus/``: ``fmus/`` holds what
the FMUs carry and how they are built, and its modules are copied into an
FMU when a component imports them; these run on the host only, in the
commands, the build and the co-simulation.  It imports nothing of the
project's other packages (tests/project/test_imports.py), and its import loads
nothing: each module is imported by name.
"""
