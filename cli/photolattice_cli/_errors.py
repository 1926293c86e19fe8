"""Turn the library's input errors into one-line messages and exit code 2."""

import functools

import click

from photolattice import InputError


class UsageFailure(click.ClickException):
    """A user error: printed as ``Error: ...``, exit code 2."""

    exit_code = 2


def user_errors(func):
    """Decorator: re-raise :class:`photolattice.InputError` as a click error with exit code 2."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        try:
            return func(*args, **kwargs)
        except InputError as exc:
            raise UsageFailure(str(exc)) from None

    return wrapper
