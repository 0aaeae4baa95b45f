"""The project's FMI components, one sub-package per FMU.

Each sub-package holds a pure model (``model.py``, plain Python, no FMI), a
thin pythonfmu adapter (``fmu.py``), a README and a reference result.  The FMI
plumbing they share lives in :mod:`fmus.fmi_slave`.
"""
