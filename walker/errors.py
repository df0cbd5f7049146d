"""User-facing errors.

Everything a user can get wrong (a malformed cirrus file, a parameter out of range, a leg number
that does not exist) raises :class:`WalkerInputError`. The CLI turns it into exit status 2 and one
line on stderr; library users get an ordinary ``ValueError`` subclass.

What the run itself cannot get past (a full disk, a lost cluster scheduler) raises
:class:`WalkerFault`: the CLI prints its one line (which says what was kept) and exits with 1.
"""


class WalkerInputError(ValueError):
    """Bad input from the user: the message names the problem (and the file and line, if any)."""


class WalkerFault(RuntimeError):
    """The run could not go on (a file could not be written, the cluster went away); the message
    names the file or the address and says what was kept."""
