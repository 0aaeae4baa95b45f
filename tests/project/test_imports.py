"""The product's imports, measured from its source: no circle, and no import
from a lower floor to a higher one.

Floors, lowest first: the utilities (``quadpayload_util``), the models
(``fmus/*/model.py``, ``component.py`` and the pure modules they use), the
FMI adapters and the FMUs' build (``fmus/fmi_slave.py``, ``fmi3_slave.py``,
``fmus/*/fmu.py``, ``fmus/build.py``, ...), the co-simulation (``cosim/``),
its API (``cosim/api.py``, ``cosim/sweeps/api.py``) and the command lines
and benchmarks (``cosim/run.py``, ``cosim/sweep.py``, ``cosim/cli.py``,
``build_fmus.py``, ``benchmarks/``).  Every import statement counts, at the
top of a module or inside a function (a deferred import is still a
dependency); what Python imports on the way (a package's ``__init__``) does
not, and neither does ``importlib.import_module`` with a computed name.
"""
import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

#: the floors, lowest first
FLOORS = ("utilities", "models", "fmi and build", "co-simulation", "api", "commands")

#: Imports that break the rules today, each fixed elsewhere: delete the
#: entry when its import is gone (the test then fails until it is).
KNOWN_VIOLATIONS = {
}

#: the FMI adapters and the build among the modules of fmus/ (the rest are models)
FMI_AND_BUILD = {"fmus.fmi_slave", "fmus.fmi3_slave", "fmus.slave_common", "fmus.io_blocks", "fmus.build_python",
                 "fmus.build", "fmus.plant3d.derive", "fmus.plant.derive", "fmus.coop_plant.derive", "fmus.codegen"}
#: the API among the modules of cosim/ (above the co-simulation)
API = {"cosim.api", "cosim.sweeps.api", "cosim"}
#: the command lines among the modules of cosim/ (the top floor, with the build's scripts and the benchmarks)
COMMANDS = {"cosim.run", "cosim.sweep", "cosim.cli", "cosim.sweeps.cli", "cosim.engines.__main__", "cosim._entry"}


def floor(module):
    """The floor of ``module`` (a dotted name), or None if no rule places it."""
    top = module.split(".")[0]
    if top == "quadpayload_util":
        return "utilities"
    if top == "fmus":
        return "fmi and build" if module in FMI_AND_BUILD or module.endswith(".fmu") else "models"
    if top == "cosim":
        # cosim/__init__ is the API's face: it hands out cosim.simulate and cosim.sweep (deferred)
        return "commands" if module in COMMANDS else "api" if module in API else "co-simulation"
    if top in ("build_fmus", "build_fmus3", "benchmarks", "scripts"):
        return "commands"
    return None


def product_modules(root=ROOT):
    """Dotted name -> path of every module of the product."""
    paths = [*root.glob("quadpayload_util/**/*.py"), *root.glob("fmus/**/*.py"), *root.glob("cosim/**/*.py"),
             *root.glob("build_fmus*.py"), *root.glob("benchmarks/*.py"), *root.glob("scripts/*.py")]
    modules = {}
    for path in sorted(paths):
        parts = list(path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        modules[".".join(parts)] = path
    return modules


def imported(module, path, modules):
    """The product modules ``module`` (at ``path``) imports, as a set of dotted names."""
    tree = ast.parse(path.read_text(), str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module
            for alias in node.names:  # from package import module, or a name of the module
                names.add(f"{source}.{alias.name}" if f"{source}.{alias.name}" in modules else source)
    found = set()
    for name in names:
        while name and name not in modules:  # a name inside a module: the module
            name = name.rpartition(".")[0]
        if name and name != module:
            found.add(name)
    return found


def import_graph(root=ROOT):
    modules = product_modules(root)
    return {module: imported(module, path, modules) for module, path in modules.items()}


def upward(graph):
    """The edges from a lower floor to a higher one, as (importer, imported)."""
    return sorted((a, b) for a, targets in graph.items() for b in targets
                  if FLOORS.index(floor(a)) < FLOORS.index(floor(b)))


def circles(graph):
    """The import circles: each a list of modules, the first repeated at the end
    (Tarjan's strongly connected components, one cycle shown in each)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def connect(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(_cycle(graph, set(component)))

    for v in sorted(graph):
        if v not in index:
            connect(v)
    return found


def _cycle(graph, component):
    """One cycle through the smallest module of a strongly connected ``component``."""
    start = min(component)
    paths, seen = [[start]], {start}
    while paths:
        path = paths.pop(0)
        for w in sorted(graph[path[-1]] & component):
            if w == start:
                return path + [start]
            if w not in seen:
                seen.add(w)
                paths.append(path + [w])
    raise AssertionError(component)


def without_known(graph):
    return {a: {b for b in targets if (a, b) not in KNOWN_VIOLATIONS} for a, targets in graph.items()}


@pytest.fixture(scope="module")
def graph():
    return import_graph()


def test_every_module_has_a_floor(graph):
    assert [m for m in graph if floor(m) is None] == []


def test_no_import_from_a_lower_floor_to_a_higher_one(graph):
    found = [f"{a} ({floor(a)}) imports {b} ({floor(b)})" for a, b in upward(without_known(graph))]
    assert found == [], "\n".join(found)


def test_no_import_circle(graph):
    found = [" -> ".join(cycle) for cycle in circles(without_known(graph))]
    assert found == [], "\n".join(found)


def test_the_known_violations_are_still_there(graph):
    """An entry of KNOWN_VIOLATIONS whose import is gone: delete the entry."""
    gone = [edge for edge in KNOWN_VIOLATIONS if edge[1] not in graph.get(edge[0], ())]
    assert gone == [], f"fixed: delete {gone} from KNOWN_VIOLATIONS in tests/project/test_imports.py"


def test_the_utilities_import_only_the_standard_library_and_each_other(graph):
    outside = sorted((a, b) for a, targets in graph.items() if floor(a) == "utilities" for b in targets
                     if floor(b) != "utilities")
    assert outside == []


def test_the_checks_find_an_upward_import_and_a_circle(tmp_path):
    """The measurement itself, on a tree made for it: a model importing the
    co-simulation, and two co-simulation modules importing each other."""
    (tmp_path / "fmus" / "plant").mkdir(parents=True)
    (tmp_path / "cosim").mkdir()
    for folder in ("fmus", "fmus/plant", "cosim"):
        (tmp_path / folder / "__init__.py").write_text("")
    (tmp_path / "fmus" / "plant" / "model.py").write_text("def f():\n    from cosim.results import write_csv\n")
    (tmp_path / "cosim" / "results.py").write_text("from . import system\n")
    (tmp_path / "cosim" / "system.py").write_text("from cosim.results import x\nfrom fmus.plant import model\n")
    graph = import_graph(tmp_path)
    assert graph["fmus.plant.model"] == {"cosim.results"}
    assert graph["cosim.results"] == {"cosim.system"}
    assert upward(graph) == [("fmus.plant.model", "cosim.results")]
    assert circles(graph) == [["cosim.results", "cosim.system", "cosim.results"]] or \
        circles(graph) == [["cosim.results", "cosim.system", "fmus.plant.model", "cosim.results"]]


def test_one_name_per_module_across_floors(graph):
    """No two modules of the packages share a file name, but for those that
    name the same role in each folder (``model``, ``component``, ``fmu`` of
    every component folder, a plant's ``derive``: the build-time generator
    of its checked-in equations, the API of the run and of the sweep, a folder's
    ``common`` and ``cli``).  The benchmarks are scripts named for what they
    measure, outside the packages."""
    shared = {"model", "component", "fmu", "derive", "api", "common", "_entry", "cli"}
    by_name = {}
    for module in graph:
        if module.split(".")[0] not in ("benchmarks", "scripts", "build_fmus", "build_fmus3"):
            by_name.setdefault(module.rpartition(".")[2], []).append(module)
    repeated = {name: modules for name, modules in by_name.items() if len(modules) > 1 and name not in shared}
    assert repeated == {}


def test_one_class_name_per_concept():
    """No two classes of the packages share a name (``Plan`` and ``_Plan``
    count as one), but a component's class and the model it wraps, which
    are both named for the component's FMU."""
    by_name = {}
    for path in sorted([*ROOT.glob("quadpayload_util/**/*.py"), *ROOT.glob("fmus/**/*.py"), *ROOT.glob("cosim/**/*.py")]):
        for node in ast.parse(path.read_text(), str(path)).body:
            if isinstance(node, ast.ClassDef):
                by_name.setdefault(node.name.lstrip("_"), []).append(path.relative_to(ROOT).as_posix())
    repeated = {name: paths for name, paths in by_name.items() if len(paths) > 1
                and sorted(Path(p).name for p in paths) != ["component.py", "model.py"]}
    assert repeated == {}


#: the commands a user runs by path, each of which starts with the one preamble
#: (cosim/cli.py is the console script's module, entered after ``import cosim``;
#: cosim/engines/__main__.py is the engines' child process, which the product starts)
COMMAND_SCRIPTS = ["cosim/run.py", "cosim/sweep.py", "build_fmus.py", "build_fmus3.py",
                   *(p.relative_to(ROOT).as_posix() for p in sorted(ROOT.glob("benchmarks/*.py"))
                     if 'if __name__ == "__main__"' in p.read_text())]


def _calls(nodes, dotted):
    """Whether any call among ``nodes`` (and inside them) calls ``dotted`` (``"a.b"``)."""
    owner, name = dotted.split(".")
    return any(isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute) and n.func.attr == name
               and isinstance(n.func.value, ast.Name) and n.func.value.id == owner
               for node in nodes for n in ast.walk(node))


@pytest.mark.parametrize("script", COMMAND_SCRIPTS)
def test_every_command_starts_with_the_one_preamble(script):
    """Its first statement after the docstring holds Ctrl-C and checks the
    install (``_entry.start(__file__)``, quadpayload_util/entry.py), its last
    runs ``main`` through ``_entry.run``, and it handles SIGINT nowhere else
    at its top."""
    tree = ast.parse((ROOT / script).read_text())
    body = tree.body[1:] if isinstance(tree.body[0], ast.Expr) else tree.body
    first, last = body[0], body[-1]
    assert isinstance(first, ast.If) and "__main__" in ast.unparse(first.test), ast.unparse(first)[:120]
    assert _calls(first.body, "_entry.start"), ast.unparse(first)
    assert isinstance(last, ast.If) and _calls(last.body, "_entry.run"), ast.unparse(last)
    assert not _calls(body, "signal.signal") and not _calls(body, "_signal.signal")
    rebound = [ast.unparse(n)[:60] for n in body if (isinstance(n, (ast.FunctionDef, ast.ClassDef)) and n.name == "_entry")
               or (isinstance(n, ast.Assign) and any(getattr(t, "id", None) == "_entry" for t in n.targets))]
    assert rebound == [], f"{script} binds _entry again, and its last line would call that"
