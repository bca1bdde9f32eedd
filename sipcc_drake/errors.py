"""Exceptions of sipcc_drake.

Bad input is an exception; a solve that does not converge is a status in its
result, never an exception.
"""

from __future__ import annotations


class SipccError(Exception):
    """Root of every error this package raises on purpose."""


class InputError(SipccError, ValueError):
    """A value given by the caller is outside what is accepted (field named in the message)."""


class ModelError(SipccError):
    """A robot or object model cannot be found, parsed or used (file named in the message)."""


class MeshError(ModelError):
    """A mesh file is missing, unreadable, of an unsupported format, or not closed."""
