"""How the scripts of this folder reach the one start of every command,
quadpayload_util/entry.py: by its path, so that it can say in one line that
the project is not installed (run by path, a script's folder is the first on
``sys.path``, and this file is found before any package)."""
import importlib.util as _util
import os as _os

_PATH = _os.path.join(_os.path.dirname(_os.path.dirname(_os.path.abspath(__file__))), "quadpayload_util", "entry.py")
_SPEC = _util.spec_from_file_location("_quadpayload_entry", _PATH)
_ENTRY = _util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(_ENTRY)
start, run, guard = _ENTRY.start, _ENTRY.run, _ENTRY.guard
