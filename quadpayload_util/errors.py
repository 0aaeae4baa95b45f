"""The project's errors: the co-simulation's, which its build, its files and its archive checks raise too."""


class CosimError(Exception):
    """A run that cannot go on; the message says why, in the user's terms."""


class ConfigurationError(CosimError):
    """The system does not fit together: unknown names, mismatched ports."""
