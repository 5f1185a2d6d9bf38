"""The project's own error: anything a user can cause (bad spec, unknown gait, bad flag).

The CLI prints its message and exits with code 2, never a traceback; anything else is a bug. An
OSError is the user's too when it says something about the machine rather than the code (a full
disk, a read-only folder, a file where a folder belongs): user_os_error words it with a hint.
"""

import errno

# module -> requirement of what training, replays and exports import (plots, the report, list and status don't)
TRAINING_STACK = {"torch": "torch==2.13.0", "stable_baselines3": "stable-baselines3", "tensorboard": "tensorboard"}


class ReproError(Exception):
    """A user-facing error whose message says which file, which key, what is allowed."""

    exit_code = 2


class TrainingDiverged(ReproError):
    """Non-finite network weights or losses: the run ends as diverged, with the step and the cause
    in its metadata. An outcome of the experiment, not a bug: retraining would diverge again."""

    def __init__(self, cause: str, steps: int) -> None:
        super().__init__(f"training diverged at {steps:,} steps: {cause}")
        self.cause, self.steps = cause, steps


# errno -> what to do about it: the failures of a machine, not of the code
_USER_ERRNOS = {
    errno.ENOSPC: "free some space on that disk (or point REPRO_RESULTS / REPRO_FIGURES elsewhere) and rerun",
    errno.EDQUOT: "your disk quota is used up: free some space and rerun",
    errno.EROFS: "that file system is read-only: point REPRO_RESULTS / REPRO_FIGURES at a writable folder",
    errno.EACCES: "you lack permission there: fix its permissions or work in a folder of your own",
    errno.EPERM: "you lack permission there: fix its permissions or work in a folder of your own",
    errno.ENOTDIR: "a file stands where a folder belongs: move that file away and rerun",
    errno.EISDIR: "a folder stands where a file belongs: move that folder away and rerun",
    errno.EEXIST: "a file stands where a folder belongs: move that file away and rerun",
    errno.EMFILE: "too many open files: raise `ulimit -n` and rerun",
    errno.ENAMETOOLONG: "a name is too long for this file system: use a shorter spec or folder name",
}


def user_os_error(exc: BaseException) -> str | None:
    """A one-line message with a hint if `exc` is an OSError the user can fix, else None (a bug)."""
    if not isinstance(exc, OSError) or exc.errno not in _USER_ERRNOS:
        return None
    where = f"{exc.filename}: " if exc.filename else ""
    return f"{where}{exc.strerror or exc}; {_USER_ERRNOS[exc.errno]}"
