"""User-facing errors.

Everything a user can get wrong (a malformed cirrus file, a parameter out of range, a leg number
that does not exist) raises :class:`WalkerInputError`. The CLI turns it into exit status 2 and one
line on stderr; library users get an ordinary ``ValueError`` subclass.
"""


class WalkerInputError(ValueError):
    """Bad input from the user: the message names the problem (and the file and line, if any)."""
