"""Co-simulation of the quad-payload FMUs: the master, the system, the cases."""
from .cases import CASES, get_case
from .master import ConfigurationError, CosimError, Master, Result

__all__ = ["CASES", "get_case", "ConfigurationError", "CosimError", "Master", "Result"]
