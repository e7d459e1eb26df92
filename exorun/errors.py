"""exorun's own exceptions: each message tells the operator what to do next."""


class ExorunError(Exception):
    """Base class; the CLI prints these as one paragraph, without a traceback."""


class ConfigError(ExorunError):
    """A composed config is invalid (bad key, out-of-range value, missing file)."""


class InterpreterError(ExorunError):
    """The interpreter produced no valid structured reply."""


class DeviceFault(ExorunError):
    """The device left its safe envelope; torque has been (or must be) zeroed."""


class RecordError(ExorunError):
    """Persisted records are inconsistent with the run being resumed."""


class CorruptFileError(ExorunError):
    """A file exorun reads back is damaged or out of range; nothing was used from it."""
