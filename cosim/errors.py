"""The co-simulation's errors, shared by the master and its loading."""


class CosimError(Exception):
    """A run that cannot go on; the message says why, in the user's terms."""


class ConfigurationError(CosimError):
    """The system does not fit together: unknown names, mismatched ports."""
