"""Exceptions of sipcc_drake.

Bad input is an exception; a solve that does not converge is a status in its
result, never an exception.
"""

from __future__ import annotations


class SipccError(Exception):
    """Root of every error this package raises on purpose."""


class InputError(SipccError, ValueError):
    """A value given by the caller is outside what is accepted (field named in the message).

    field: the argument or GraspCase field at fault (``"mass"``, ``"object_pose"``), or None.
    With a field, ``problem`` is the message without it ("must be > 0 kg, got -1") and the
    message is ``"<field> <problem>"``; an app that knows its own name for the field (a flag)
    words the error with that instead: ``e.named("--mass")``.
    """

    def __init__(self, message: str, *, field: str | None = None) -> None:
        self.field = field
        self.problem = message
        super().__init__(f"{field} {message}" if field else message)

    def named(self, name: str) -> str:
        """The message with ``name`` in place of the field (the message itself without a field)."""
        return f"{name} {self.problem}" if self.field else str(self)


class ModelError(SipccError):
    """A robot or object model cannot be found, parsed or used (file named in the message)."""


class MeshError(ModelError):
    """A mesh file is missing, unreadable, of an unsupported format, or not closed."""


class UnresolvedPackageError(InputError, ModelError):
    """A robot description names a package (package://NAME/...) that is found nowhere.

    The message names the package and every place searched (models.packages).
    """
