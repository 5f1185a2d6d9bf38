"""The project's own error: anything a user can cause (bad spec, unknown gait, bad flag).

The CLI prints its message and exits with code 2, never a traceback; anything else is a bug.
"""


class ReproError(Exception):
    """A user-facing error whose message says which file, which key, what is allowed."""

    exit_code = 2
