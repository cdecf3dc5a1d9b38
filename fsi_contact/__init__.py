"""fsi-contact: monolithic, truly transient fluid-structure interaction with contact.

The public API (fsi_contact/api.py): load_config, run, resume, open_run, Result, and the
errors FsiContactError (anything a user can fix), SimulationStopped, Interrupted. It is
loaded on first use, so `import fsi_contact` (and the command line) stays quick.
"""

__version__ = "0.2.0"

_API = ("load_config", "run", "resume", "open_run", "Result", "Config", "RESUMABLE",
        "FsiContactError", "SimulationStopped", "Interrupted", "WriteStopped")


def __getattr__(name: str):
    if name in _API:
        from . import api

        return getattr(api, name)
    raise AttributeError(f"module 'fsi_contact' has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *_API])
