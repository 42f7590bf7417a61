"""``cmech serve``: the API, the editor and the viser view."""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["UVICORN", "serve"]

UVICORN: dict[str, Any] = {"ws_per_message_deflate": False}
"""uvicorn's options for the server: no per-message compression on the live websocket (compressing every result
cost the event loop about 1 ms per edit; the editor's results travel over a local or fast link)."""


def serve(args: argparse.Namespace) -> int:
    import uvicorn

    from solver import warm_up

    from ._app import create_app
    from ._viser import SceneView

    warm_up()  # load the compiled kernels now, so the first request does not pay for them
    scene = None
    if not args.no_viser:
        scene = SceneView(host=args.host, port=args.viser_port or args.port + 1)
    app = create_app(scene=scene)
    url = f"http://{args.host}:{args.port}/"
    print(f"cmech editor: {url}   (API docs: {url}docs" + (f", 3D view: {scene.url})" if scene else ")"),
          flush=True)
    try:
        uvicorn.run(app, host=args.host, port=args.port, log_level=args.log_level, **UVICORN)
    finally:
        if scene is not None:
            scene.stop()
    return 0
