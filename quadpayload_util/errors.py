"""The project's errors: the co-simulation's, which its build, its files and its archive checks raise too."""


class CosimError(Exception):
    """A run that cannot go on; the message says why, in the user's terms."""


class ConfigurationError(CosimError):
    """The system does not fit together: unknown names, mismatched ports."""


class LoadError(CosimError):
    """An instance would not start: an FMU's library would not load, or its
    fmi2Instantiate failed; the message carries what the FMU logged."""
