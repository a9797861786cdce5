"""The console's own errors, and the families the command line turns into exit code 2."""

from __future__ import annotations

from inputs.errors import InputError
from sim.errors import SimError


class ConsoleError(Exception):
    """A usage or configuration problem found by the console itself."""


# Everything a user can cause with a bad file or argument: a clear message, exit code 2.
USER_ERRORS: tuple[type[Exception], ...] = (InputError, SimError, ConsoleError)
