"""cmech server: FastAPI REST/WebSocket API over the solver, the web editor, and a viser 3D view.

Public surface::

    from server import create_app, SceneView, Limits

(The names load on first use: a worker process of the server imports only what its jobs need.)
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from ._app import create_app
    from ._limits import Limits
    from ._viser import SceneView

__all__ = ["create_app", "Limits", "SceneView"]

_WHERE = {"create_app": "._app", "Limits": "._limits", "SceneView": "._viser"}


def __getattr__(name: str) -> Any:
    if name not in _WHERE:
        raise AttributeError(f"module 'server' has no attribute {name!r}")
    return getattr(importlib.import_module(_WHERE[name], __name__), name)
