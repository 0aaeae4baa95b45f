"""Build the project's FMUs and the systems' SSPs: ``python build_fmus.py [--out build]``.

Writes ``<out>/fmus/*.fmu`` (FMI 2.0), ``<out>/fmus3/*.fmu`` (FMI 3.0),
``<out>/QuadPayload.ssp`` and the other systems' SSPs, one ``<out>/<case>.ssp``
per case, and the planar closed loop as one FMU,
``<out>/fmus/QuadPayloadClosedLoop.fmu`` (``cosim/container.py``).

The command over the build's library: the FMUs are built by
``fmus/build.py``, what is assembled from them (the SSPs, the closed loop)
by ``cosim/assembly.py``; ``python build_fmus3.py`` is this command with
``--fmi 3``.
"""
if __name__ == "__main__":  # the command's start: Ctrl-C held, the install checked (quadpayload_util/entry.py)
    from quadpayload_util import entry as _entry

    _entry.start(__file__)

import argparse  # noqa: E402
import sys  # noqa: E402

from cosim.assembly import build_all, build_all3  # noqa: E402
from fmus.build import COMPONENTS  # noqa: E402
from quadpayload_util.files import OutputError, WriteError, output_folder  # noqa: E402
from quadpayload_util.locations import build_dir  # noqa: E402


def main(argv=None, fmi="both"):
    """The command: ``argv`` its options (default ``sys.argv[1:]``), ``fmi``
    the default of ``--fmi``; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(build_dir()),
                        help="build folder: FMUs go to OUT/fmus, the SSPs to OUT (default: the checkout's build, "
                             "installed without one $XDG_DATA_HOME/quadpayload; QUADPAYLOAD_BUILD_DIR if set)")
    parser.add_argument("--no-readme", action="store_true",
                        help="do not refresh the variable tables in fmus/*/README.md")
    parser.add_argument("--fmi", choices=("2", "3", "both"), default=fmi,
                        help=f"FMI version of the FMUs: 2 (OUT/fmus), 3 (OUT/fmus3) or both (default {fmi})")
    parser.add_argument("components", nargs="*", help=f"any of {', '.join(COMPONENTS)} (default: all)")
    args = parser.parse_args(argv)
    unknown = [c for c in args.components if c not in COMPONENTS]
    if unknown:
        parser.error(f"unknown component(s) {', '.join(unknown)}; known: {', '.join(COMPONENTS)}")
    try:
        output_folder(args.out)  # before anything is built
    except OutputError as error:
        parser.error(str(error))
    components = tuple(args.components) or tuple(COMPONENTS)
    try:
        if args.fmi in ("2", "both"):
            build_all(args.out, components, readmes=not args.no_readme)
        if args.fmi in ("3", "both"):
            build_all3(args.out, components)  # the FMI 3.0 FMUs (docs/fmi3.md)
    except WriteError as error:  # every file is renamed into place when complete: nothing half-written is left
        print(f"error: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted: the FMUs and SSPs built so far are complete; run the same command again for the rest",
              file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(_entry.run(main))
