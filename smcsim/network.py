"""Network defaults: every service smcsim starts listens on loopback unless asked otherwise.

Kept apart from :mod:`smcsim.viz` so that the command line can show them without importing
Rerun.
"""

__all__ = [
    "CONNECT_TIMEOUT_S",
    "DEFAULT_BIND",
    "DEFAULT_GRPC_PORT",
    "DEFAULT_VIEWER",
    "DEFAULT_WEB_PORT",
]

DEFAULT_BIND = "127.0.0.1"
DEFAULT_GRPC_PORT = 9876
DEFAULT_WEB_PORT = 9090
DEFAULT_VIEWER = f"rerun+http://{DEFAULT_BIND}:{DEFAULT_GRPC_PORT}/proxy"
CONNECT_TIMEOUT_S = 5.0  # how long a Dask scheduler (--scheduler) may take to answer
