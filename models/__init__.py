"""MJCF models shipped with smcsim, found with :func:`model_path`.

This folder is installed as ``smcsim.models`` (``package-dir`` in ``pyproject.toml``).
"""

from importlib import resources
from pathlib import Path


def model_path(name: str = "cartpole.xml") -> Path:
    """Path of a shipped MJCF file; works from a checkout and after ``pip install .``."""
    path = Path(str(resources.files(__name__).joinpath(name)))
    if not path.is_file():
        raise FileNotFoundError(f"model {name!r} is not shipped with smcsim (looked at {path})")
    return path
