"""The one exception type for bad user input.

Everything a user can get wrong (a scenario key, a controller name, a file) raises
:class:`InputError` with one line that names the field; the CLI prints that line
and exits with code 2.
"""


class InputError(ValueError):
    """Bad user input; ``str(err)`` is one line naming the field."""
