"""Turn the library's errors into one-line messages: exit code 2 for bad input, 1 for numerics."""

import functools

import click

from photolattice import InputError, NumericalError


class UsageFailure(click.ClickException):
    """A user error: printed as ``Error: ...``, exit code 2."""

    exit_code = 2


class ComputationFailure(click.ClickException):
    """A numerical step that failed (singular lattice, iterations that did not settle): exit code 1."""

    exit_code = 1


def user_errors(func):
    """Decorator: :class:`photolattice.InputError` -> exit 2, :class:`NumericalError` -> exit 1."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        try:
            return func(*args, **kwargs)
        except InputError as exc:
            raise UsageFailure(str(exc)) from None
        except NumericalError as exc:
            raise ComputationFailure(str(exc)) from None

    return wrapper
