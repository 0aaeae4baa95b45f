"""The cooperative plant's derivative as straight-line code; writes ``derivatives_n<N>.py``.

Run ``python -m fmus.coop_plant.derive`` to regenerate
``fmus/coop_plant/derivatives_n1.py`` .. ``derivatives_n6.py``; ``--out
FOLDER`` writes them elsewhere, ``--check`` only reports whether the
checked-in files are up to date (the tests run it).  Build-time code: the
plant and its FMUs import the generated modules, never this file (the build
leaves every ``derive.py`` out of the FMUs).

What is generated: for every number of quads ``N`` (1 to 6, the plant's
range), both payload kinds (point mass, rigid body) and each of the ``2^N``
sets of taut cables, one function ``maker(p) -> f`` where ``f(y, u) ->
(dy/dt, tensions)`` is :meth:`fmus.coop_plant.model.CoopModel.derivative`
with the equations of :mod:`fmus.coop_plant.model` written out for that N,
payload kind and taut set, and ``p`` the parameters' numbers it reads
(bound once per model: the text names them ``p0, p1, ...`` rather than
writing them out, so that it depends on N, the payload kind and the taut
set alone).  Beside each maker, the keys of its numbers in order
(:func:`fmus.coop_plant.model.parameter_number` turns a key into a model's
number).  Why straight-line code: the derivative is most of a cooperative
system's step, and in CPython the loops, indexing and tuples around its
arithmetic (``CoopModel.derivative_loops``) cost as much again as the
arithmetic.

Layout: one module per N, holding both payload kinds (an FMU's
``payload_model`` parameter picks one at run time, so both are needed),
imported when the first model of that N is built, not when the plant
imports.  Why per N: the text grows as ``N 2^N`` (8 KB for N = 1, 26 KB for
2, 74 KB for 3, 191 KB for 4, 473 KB for 5, 1.1 MB for 6), and the FMU of
``CoopPlant<N>`` carries only its own N's module (``carried`` in
fmus/build.py), so no FMU carries the megabyte of N = 6.  N = 5 and 6 stay
generated rather than taking a general path (the tensions solved in loops,
as ``derivative_loops``): they cost the FMUs and the plant's import nothing,
only disk, and a general path would be a second form of the equations that
rounds differently (``T n / m`` against ``(T / m) n``), so the numbers of
N = 5 and 6 would depend on which form ran.

Cost of a module's import (its own time in ``python -X importtime``, a fresh
interpreter, the fastest of five on a loaded 2-core machine), without its
cached bytecode (``.pyc``) and with it, beside the cost of compiling the
same functions' text in the process instead, when the first model of an N
is built (the alternative to checked-in files; the fastest of three):

=====  ======  ============  =========  ===============
N      size    without .pyc  with .pyc  compiled in process
=====  ======  ============  =========  ===============
1      8 KB    8 ms          0.2 ms     2.5 ms
2      26 KB   20 ms         0.3 ms     15 ms
3      74 KB   75 ms         0.5 ms     42 ms
4      191 KB  150 ms        1.1 ms     143 ms
5      473 KB  480 ms        2.6 ms     382 ms
6      1.1 MB  1.4 s         13 ms      0.96 s
=====  ======  ============  =========  ===============

Python writes the ``.pyc`` on the first import where the folder is writable
(and ``PYTHONDONTWRITEBYTECODE`` is unset); an FMU's resources are
extracted afresh by most hosts, so an FMU's first instantiation in a process
pays the first column (20 to 150 ms for the FMUs' N = 2 to 4).  Per
evaluation a generated function is, to the bytecode, the same text compiled
in the process (so the same floats at the same cost: about 20 microseconds
for N = 2 with both cables taut on a rigid payload, against about 40 for
``derivative_loops``, on the same loaded machine).
"""
import argparse
import itertools
import sys
from pathlib import Path

from ..codegen import HEADER
from .model import _LIMIT

FOLDER = Path(__file__).resolve().parent
COMMAND = "python -m fmus.coop_plant.derive"
#: The numbers of quads the plant carries (fmus/coop_plant/model.py's CoopModel).
QUAD_COUNTS = range(1, 7)


def module_name(n):
    """The generated module of ``n`` quads (in fmus/coop_plant/)."""
    return f"derivatives_n{n}"


def maker_name(rigid, taut):
    """The maker's name for a payload kind and a taut set: ``rigid_0110``,
    ``point_1``: one digit per cable, 1 where it is taut."""
    return ("rigid_" if rigid else "point_") + "".join("1" if t else "0" for t in taut)


def derivative_lines(n, rigid, taut, number):
    """The lines of ``f``'s body for ``n`` quads, the payload kind
    ``rigid`` and the taut set ``taut``; ``number(key)`` gives the name of a
    parameter's number (the keys of :func:`fmus.coop_plant.model.parameter_number`)."""
    base = 12 * n
    g = number("g")
    L = []
    w = L.append
    for i in range(n):
        k = 12 * i
        w(f"ph{i}, th{i}, ps{i} = y[{k + 3}], y[{k + 4}], y[{k + 5}]")
        w(f"wx{i}, wy{i}, wz{i} = y[{k + 9}], y[{k + 10}], y[{k + 11}]")
        w(f"if not {-_LIMIT!r} < th{i} < {_LIMIT!r}:")
        w(f"    raise _angle_error('theta of quad {i + 1}', th{i})")
        w(f"f{i}, tx{i}, ty{i}, tz{i} = u[{i}]")
        w(f"cf{i}, sf{i}, ct{i}, st{i}, cp{i}, sp{i} = cos(ph{i}), sin(ph{i}), cos(th{i}), sin(th{i}), "
          f"cos(ps{i}), sin(ps{i})")
        w(f"fm{i} = f{i} / {number(('m', i))}")
        w(f"ax{i} = fm{i} * (cp{i} * st{i} * cf{i} + sp{i} * sf{i})")
        w(f"ay{i} = fm{i} * (sp{i} * st{i} * cf{i} - cp{i} * sf{i})")
        w(f"az{i} = fm{i} * ct{i} * cf{i} - {g}")
        w(f"e{i} = (sf{i} * wy{i} + cf{i} * wz{i}) / ct{i}")
    w(f"xL, yL, zL, uL, vL, wL = y[{base}:{base + 6}]")
    if rigid:
        JLx, JLy, JLz = (number(("J_L", a)) for a in range(3))
        w(f"pL, tL, sL = y[{base + 6}], y[{base + 7}], y[{base + 8}]")
        w(f"if not {-_LIMIT!r} < tL < {_LIMIT!r}:")
        w("    raise _angle_error('theta_L of the payload', tL)")
        w(f"bx, by, bz = y[{base + 9}], y[{base + 10}], y[{base + 11}]")
        dzy, dxz, dyx = number("JLz-JLy"), number("JLx-JLz"), number("JLy-JLx")
        w(f"d0x, d0y, d0z = -({dzy}) * by * bz / {JLx}, -({dxz}) * bz * bx / {JLy}, "
          f"-({dyx}) * bx * by / {JLz}")
        w("cf, sf, ct, st, cp, sp = cos(pL), sin(pL), cos(tL), sin(tL), cos(sL), sin(sL)")
        w("eL = (sf * by + cf * bz) / ct")
        w("R0, R1, R2 = cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf")
        w("R3, R4, R5 = sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf")
        w("R6, R7, R8 = -st, ct * sf, ct * cf")
        w("Wx, Wy, Wz = R0 * bx + R1 * by + R2 * bz, R3 * bx + R4 * by + R5 * bz, R6 * bx + R7 * by + R8 * bz")
    idx = [i for i in range(n) if taut[i]]
    for i in idx:
        k = 12 * i
        if rigid:
            rx, ry, rz = (number(("r", i, a)) for a in range(3))
            w(f"sx{i}, sy{i}, sz{i} = R0 * {rx} + R1 * {ry} + R2 * {rz}, R3 * {rx} + R4 * {ry} + R5 * {rz}, "
              f"R6 * {rx} + R7 * {ry} + R8 * {rz}")
            w(f"dx{i}, dy{i}, dz{i} = y[{k}] - xL - sx{i}, y[{k + 1}] - yL - sy{i}, y[{k + 2}] - zL - sz{i}")
            w(f"qx{i}, qy{i}, qz{i} = Wy * sz{i} - Wz * sy{i}, Wz * sx{i} - Wx * sz{i}, Wx * sy{i} - Wy * sx{i}")
            w(f"ex{i}, ey{i}, ez{i} = y[{k + 6}] - uL - qx{i}, y[{k + 7}] - vL - qy{i}, y[{k + 8}] - wL - qz{i}")
        else:
            w(f"dx{i}, dy{i}, dz{i} = y[{k}] - xL, y[{k + 1}] - yL, y[{k + 2}] - zL")
            w(f"ex{i}, ey{i}, ez{i} = y[{k + 6}] - uL, y[{k + 7}] - vL, y[{k + 8}] - wL")
        w(f"di{i} = sqrt(dx{i} * dx{i} + dy{i} * dy{i} + dz{i} * dz{i})")
        w(f"nx{i}, ny{i}, nz{i} = dx{i} / di{i}, dy{i} / di{i}, dz{i} / di{i}")
        c = (f"nx{i} * ax{i} + ny{i} * ay{i} + nz{i} * (az{i} + {g}) + (ex{i} * ex{i} + ey{i} * ey{i} + ez{i} * ez{i})"
             f" / di{i}")
        if rigid:
            w(f"mx{i}, my{i}, mz{i} = R0 * nx{i} + R3 * ny{i} + R6 * nz{i}, R1 * nx{i} + R4 * ny{i} + R7 * nz{i}, "
              f"R2 * nx{i} + R5 * ny{i} + R8 * nz{i}")
            w(f"bx{i}, by{i}, bz{i} = {ry} * mz{i} - {rz} * my{i}, {rz} * mx{i} - {rx} * mz{i}, "
              f"{rx} * my{i} - {ry} * mx{i}")
            c += (f" - (nx{i} * (Wy * qz{i} - Wz * qy{i}) + ny{i} * (Wz * qx{i} - Wx * qz{i}) + nz{i} * "
                  f"(Wx * qy{i} - Wy * qx{i})) - (bx{i} * d0x + by{i} * d0y + bz{i} * d0z)")
        w(f"c{i} = {c}")

    def entry(i, j):
        """``A_ij`` (the module docstring of fmus/coop_plant/model.py)."""
        text = f"(nx{i} * nx{j} + ny{i} * ny{j} + nz{i} * nz{j}) / {number('m_L')}"
        if rigid:
            text += f" + bx{i} * bx{j} / {JLx} + by{i} * by{j} / {JLy} + bz{i} * bz{j} / {JLz}"
        if i == j:
            text += f" + {number(('1/m', i))}"
        return text

    if len(idx) == 1:
        i = idx[0]
        w(f"T{i} = c{i} / ({entry(i, i)})")
    elif len(idx) == 2:
        i, j = idx
        w(f"a00, a01, a11 = {entry(i, i)}, {entry(i, j)}, {entry(j, j)}")
        w("det = a00 * a11 - a01 * a01")
        w(f"T{i}, T{j} = (a11 * c{i} - a01 * c{j}) / det, (a00 * c{j} - a01 * c{i}) / det")
    elif idx:
        rows = ", ".join("[" + ", ".join(entry(i, j) for j in idx) + "]" for i in idx)
        w(f"{', '.join(f'T{i}' for i in idx)}, = cholesky_solve([{rows}], [{', '.join(f'c{i}' for i in idx)}])")
    dy = []
    for i in range(n):
        acc = [f"ax{i}", f"ay{i}", f"az{i}"]
        if i in idx:
            acc = [f"{a} - T{i} * n{c}{i} / {number(('m', i))}" for a, c in zip(acc, "xyz")]
        q = {key: number((key, i)) for key in ("Jx", "Jy", "Jz", "Jz-Jy", "Jx-Jz", "Jy-Jx")}
        dy += [f"y[{12 * i + 6}]", f"y[{12 * i + 7}]", f"y[{12 * i + 8}]",
               f"wx{i} + e{i} * st{i}", f"cf{i} * wy{i} - sf{i} * wz{i}", f"e{i}", *acc,
               f"(tx{i} - ({q['Jz-Jy']}) * wy{i} * wz{i}) / {q['Jx']}",
               f"(ty{i} - ({q['Jx-Jz']}) * wz{i} * wx{i}) / {q['Jy']}",
               f"(tz{i} - ({q['Jy-Jx']}) * wx{i} * wy{i}) / {q['Jz']}"]
    aL = ["0.0", "0.0", f"-{g}"]
    for i in idx:
        aL = [f"{a} + T{i} * n{c}{i} / {number('m_L')}" for a, c in zip(aL, "xyz")]
    dy += ["uL", "vL", "wL", *aL]
    if rigid:
        dw = ["d0x", "d0y", "d0z"]
        for i in idx:
            dw = [f"{d} + T{i} * b{c}{i} / {J}" for d, c, J in zip(dw, "xyz", (JLx, JLy, JLz))]
        dy += ["bx + eL * st", "cf * by - sf * bz", "eL", *dw]
    tensions = ", ".join(f"T{i}" if i in idx else "0.0" for i in range(n))
    w(f"return [{', '.join(dy)}], [{tensions}]")
    return L


def maker_source(n, rigid, taut):
    """``(source of the maker, the keys of its numbers in order)``."""
    keys = {}

    def number(key):
        """The name of a parameter's number in the generated code."""
        return keys.setdefault(key, f"p{len(keys)}")

    lines = derivative_lines(n, rigid, taut, number)
    source = (f"def {maker_name(rigid, taut)}(p):\n    " + "".join(f"{name}, " for name in keys.values()) + "= p\n"
              "    def f(y, u):\n" + "".join(f"        {line}\n" for line in lines) + "    return f\n")
    return source, tuple(keys)


def generate(n):
    """The text of ``fmus/coop_plant/derivatives_n<n>.py``."""
    parts = [HEADER.format(command=COMMAND),
             f'"""The cooperative plant\'s derivative for {n} quad{"s" if n > 1 else ""}, per payload kind and set of '
             'taut cables\n(written by fmus/coop_plant/derive.py from the equations of fmus/coop_plant/model.py).\n\n'
             "``MAKERS[(rigid, taut)]`` is ``(maker, keys)``: ``maker(p)`` returns ``f(y, u) -> (dy/dt,\n"
             "tensions)`` for the numbers ``p`` of the parameters named by ``keys``\n"
             '(fmus.coop_plant.model.parameter_number)."""\n'
             "from math import cos, sin, sqrt\n\n"
             "from .model import _angle_error, cholesky_solve\n"]
    table = []
    for rigid in (False, True):
        for taut in itertools.product((False, True), repeat=n):
            source, keys = maker_source(n, rigid, taut)
            parts.append("\n\n" + source)
            table.append(f"    {(rigid, taut)!r}: ({maker_name(rigid, taut)}, {keys!r}),\n")
    parts.append("\n\n#: (rigid payload, taut set) -> (maker, the keys of its numbers)\nMAKERS = {\n"
                 + "".join(table) + "}\n")
    return "".join(parts)


def main(argv=None):
    """``[--out FOLDER] [--check]``: write or check every N's module; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=FOLDER, help=f"the folder to write into (default {FOLDER})")
    parser.add_argument("--check", action="store_true", help="only check that the files are up to date")
    args = parser.parse_args(argv)
    if not args.out.is_dir():
        parser.error(f"--out {args.out}: not a folder")
    status = 0
    for n in QUAD_COUNTS:
        path, text = args.out / f"{module_name(n)}.py", generate(n)
        if args.check:
            if not path.exists() or path.read_text() != text:
                print(f"{path} is out of date: run {COMMAND}", file=sys.stderr)
                status = 1
            else:
                print(f"{path} is up to date")
        else:
            path.write_text(text)
            print(f"wrote {path} ({len(text.splitlines())} lines)")
    return status


if __name__ == "__main__":
    sys.exit(main())
