"""The planar plant's unforced taut dynamics, written once; writes ``taut.py``.

Run ``python -m fmus.plant.derive`` to regenerate ``fmus/plant/taut.py``;
``--out FILE`` writes elsewhere, ``--check`` only reports whether the
checked-in file is up to date (the tests run it).  Build-time code: the
plant and its FMU import ``taut.py``, never this file.

``taut.py`` holds two methods of :class:`fmus.plant.model.PlanarSystem`:

* ``derivative(self, y)``: the taut state's derivative (``taut_f``);
* ``step(self, y, h, n)``: ``n`` RK4 substeps of ``h`` with the derivative
  written into them and the cable tension at every substep boundary, or
  None as soon as a tension is negative (``taut_step``: the plant's usual
  communication step; see :func:`fmus.codegen.fused_step_source`).

Both read the constants of the step from the system's attributes of the same
names.  Why the fused step: it takes two thirds of the time of the same
substeps through the unrolled RK4 step (fmus/rk4_unrolled.py) over
``derivative`` (9 against 14 microseconds for a communication step, timed
on one machine), and a third of the time of the plain loops of
:func:`fmus.integration.rk4_plain` (27 microseconds); the tests check that
all three give the same numbers to the bit.
"""
import sys
from pathlib import Path

from .. import codegen

OUTPUT = Path(__file__).resolve().parent / "taut.py"
COMMAND = "python -m fmus.plant.derive"

#: The unforced taut dynamics: ``phi_ddot`` in closed form (fmus/plant/model.py's
#: docstring), then ``x_ddot`` and ``z_ddot`` from the first two equations;
#: ``gain = -m_l l / (M J - (m_l l)^2) u1``, ``Mg = M g``, ``at = tau_y / I_yy``.
TAUT_DYNAMICS = codegen.Dynamics(
    state=("x", "z", "phi", "th", "vx", "vz", "pd", "om"),
    constants=("gain", "u1", "mll", "M", "Mg", "at"),
    lines=("s, c = sin(phi), cos(phi)",
           "phi_ddot = gain * sin(phi - th)",
           "pd2 = pd * pd",
           "x_ddot = (u1 * sin(th) - mll * s * pd2 + mll * c * phi_ddot) / M",
           "z_ddot = (u1 * cos(th) - Mg - mll * c * pd2 - mll * s * phi_ddot) / M"),
    derivative=("vx", "vz", "pd", "om", "x_ddot", "z_ddot", "phi_ddot", "at"))
#: the state whose derivative is constant over a step: omega_y (tau_y / I_yy)
CONSTANT_RATES = (7,)
#: PlanarSystem.tension at a substep's end, from the same sin and cos of phi
TENSION = "m_l * (x_ddot * s + (z_ddot + g) * c + l * pd * pd)"


def generate():
    """The text of ``fmus/plant/taut.py``."""
    return "".join([
        codegen.HEADER.format(command=COMMAND),
        '"""The planar plant\'s unforced taut derivative and its fused RK4 step, methods of\n'
        'fmus.plant.model.PlanarSystem (written from fmus/plant/derive.py\'s TAUT_DYNAMICS)."""\n'
        "from math import cos, sin\n\n\n",
        codegen.derivative_source(TAUT_DYNAMICS, "derivative", "The taut state's derivative at ``y``."),
        "\n\n",
        codegen.fused_step_source(
            TAUT_DYNAMICS, CONSTANT_RATES, TENSION, extra=("m_l", "g", "l"), name="step",
            docstring="``(y after n RK4 substeps of h, smallest tension, tension at the end)``, or None as "
                      "soon as a tension (NaN too) is not >= 0."),
    ])


def main(argv=None):
    return codegen.main(argv, generate, OUTPUT, COMMAND, __doc__.splitlines()[0])


if __name__ == "__main__":
    sys.exit(main())
