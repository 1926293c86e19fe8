"""Error types.

Every error a user can cause derives from :class:`InputError`; the command line
turns it into a one-line message and exit code 2. Numerical failures that are
not the user's fault derive from :class:`NumericalError`.
"""


class PhotolatticeError(Exception):
    """Base class of every error raised on purpose by photolattice."""


class InputError(PhotolatticeError, ValueError):
    """Bad input: the message names the field and says what to do."""


class UnbalancedForcesError(InputError):
    """A set of rim forces that is not in force and torque equilibrium.

    Attributes
    ----------
    residual_force : (2,) ndarray
        Sum of the forces, N.
    residual_torque : float
        Sum of the moments about the disk centre, N m.
    """

    def __init__(self, message, residual_force, residual_torque):
        super().__init__(message)
        self.residual_force = residual_force
        self.residual_torque = residual_torque


class NumericalError(PhotolatticeError, RuntimeError):
    """A numerical step failed (singular system, fit that did not converge)."""
