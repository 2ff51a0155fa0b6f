"""alignav: preference-aligned robot navigation as a service (after Karnan's dissertation).

The repository's top-level folders are this package's subpackages (``alignav.models`` is ``models/``,
``alignav.server`` is ``server/``, ...): see ``pyproject.toml``'s ``package-dir``. Importing ``alignav``
imports nothing heavy; each subpackage is imported where it is used.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("alignav")
except PackageNotFoundError:  # a source tree that was never installed
    __version__ = "0+unknown"

__all__ = ["__version__"]
