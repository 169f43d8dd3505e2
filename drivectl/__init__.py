"""drivectl: a SocketCAN daemon that closes a motor drive's velocity loop adaptively."""

__version__ = "0.1.0"


def build_kind() -> str:
    """ "compiled (mypyc)" when the per-sample modules are C extensions (setup.py), else
    "pure Python" (DRIVECTL_PURE_PYTHON=1 at install, or run from a plain checkout)."""
    from drivectl.core import loop

    return "compiled (mypyc)" if not loop.__file__.endswith(".py") else "pure Python"
