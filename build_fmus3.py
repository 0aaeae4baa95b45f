"""Build the FMI 3.0 FMUs and their SSP: ``python build_fmus3.py [--out build]``, which is
``python build_fmus.py --fmi 3``.

Writes ``<out>/fmus3/<Id>.fmu`` for every component of ``fmus.build.COMPONENTS``:
FMI 3.0 co-simulation FMUs built with pythonfmu3 (``fmus/build.py``,
``build_components3``), each with the FMI 3.0 contract layer
(``fmus/native/contract3.c``) in front of pythonfmu3's library, and
``<out>/QuadPayload3.ssp``, the planar system over them (``cosim/assembly.py``;
docs/fmi3.md).
"""
if __name__ == "__main__":  # the command's start: Ctrl-C held, the install checked (quadpayload_util/entry.py)
    from quadpayload_util import entry as _entry

    _entry.start(__file__)

import sys  # noqa: E402

import build_fmus  # noqa: E402


def main(argv=None):
    """The command: ``build_fmus.py``'s options, ``--fmi 3`` by default; returns the exit status."""
    return build_fmus.main(argv, fmi="3")


if __name__ == "__main__":
    sys.exit(_entry.run(main))
