"""sipcc_drake: pose optimization with pervasive contact by SIPCC, on Drake."""

from sipcc_drake.errors import InputError, MeshError, ModelError, SipccError, UnresolvedPackageError

__all__ = ["InputError", "MeshError", "ModelError", "SipccError", "UnresolvedPackageError"]
