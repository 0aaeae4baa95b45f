"""Imported first by every benchmark script: the project as installed must be
this checkout's, or the script stops with one line (cosim/checkout.py's
guard, loaded by its path: the package may not be importable yet)."""
import importlib.util
from pathlib import Path

_PATH = Path(__file__).resolve().parent.parent / "cosim" / "checkout.py"
_SPEC = importlib.util.spec_from_file_location("_checkout", _PATH)
_CHECKOUT = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(_CHECKOUT)
_CHECKOUT.guard(_PATH)
