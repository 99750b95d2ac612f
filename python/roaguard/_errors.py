"""The exceptions roaguard raises, with the command line's messages."""


class RoaguardError(Exception):
    """Base class of roaguard's errors."""


class InputError(RoaguardError, ValueError):
    """Bad input: a model, expression, option, shape or state (the command line's exit
    code 2). The message names the file, field or value and what was expected."""


class CertificateError(RoaguardError, ValueError):
    """A certificate that does not decode, validate, or belong to the model."""


class NotCertifiedError(RoaguardError):
    """The run certified nothing (the command line's exit code 1); the message says why
    each degree stopped."""
