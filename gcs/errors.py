"""The ground station's two kinds of failure, and their exit statuses (every command: 0 done,
1 the work failed or was refused, 2 bad usage or input, 130 interrupted)."""


class ExperimentError(RuntimeError):
    """The work failed or was refused (exit status 1)."""
    code = 1


class ConfigError(ExperimentError):
    """Bad input: arguments, config files (exit status 2)."""
    code = 2


class GcsError(RuntimeError):
    """The link: the autopilot refused a request or stopped answering it."""
