"""The package's exceptions, in one place."""


class CryocoolerError(Exception):
    """Base class of every error this package raises on purpose."""


class ConfigError(CryocoolerError, ValueError):
    """A configuration file or parameter set is malformed (missing/unknown key, wrong type, bad YAML)."""


class RangeError(CryocoolerError, ValueError):
    """A value is non-finite or outside its allowed range; the message names the quantity and the range."""
