"""The project's own error: anything a user can cause (bad spec, unknown gait, bad flag).

The CLI prints its message and exits with code 2, never a traceback; anything else is a bug.
"""


class ReproError(Exception):
    """A user-facing error whose message says which file, which key, what is allowed."""

    exit_code = 2


class TrainingDiverged(ReproError):
    """Non-finite network weights or losses: the run ends as diverged, with the step and the cause
    in its metadata. An outcome of the experiment, not a bug: retraining would diverge again."""

    def __init__(self, cause: str, steps: int) -> None:
        super().__init__(f"training diverged at {steps:,} steps: {cause}")
        self.cause, self.steps = cause, steps
