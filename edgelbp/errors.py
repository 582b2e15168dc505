"""Errors raised by edgelbp.

Every error is a ``ValueError`` subclass whose message names the problem and what to do about
it, so that command-line tools can print it as one line.
"""

from __future__ import annotations


class EdgeLBPError(ValueError):
    """Base class of every error edgelbp raises on bad input."""


class ParameterError(EdgeLBPError):
    """A parameter (radius, rings, samples, hole_tolerance, metric, ...) is out of range."""


class MeshError(EdgeLBPError):
    """The mesh cannot be used: empty, non-finite coordinates, bad face indices, no faces."""


class SignalError(EdgeLBPError):
    """The scalar h (or the colours it is computed from) is missing, of the wrong length or NaN."""


class NoAdmissibleVertexError(EdgeLBPError):
    """No vertex of the mesh is admissible, so no descriptor can be built."""


class IncompatibleDescriptorsError(EdgeLBPError):
    """Descriptors with different (rings, samples, mapping) were compared."""
