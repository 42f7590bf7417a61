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

    from solver import kernels_compiled, warm_up

    from ._app import create_app
    from ._viser import SceneView

    if kernels_compiled():
        warm_up()  # load the compiled kernels now, so the first request does not pay for them
    else:
        # a fresh install: the worker processes compile the kernels while the editor is already served (a
        # solve asked for meanwhile gets a 503 that says so)
        print("cmech: the solver's worker processes are compiling its kernels (the first run of this version: "
              "about a minute); the editor is up meanwhile", flush=True)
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
