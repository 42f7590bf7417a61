"""GET /api/examples and /api/examples/{name}."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from fastapi import APIRouter, Request

from .._common import not_found
from .._models import ExampleItem, error_responses

router = APIRouter(prefix="/api", tags=["examples"])


def _examples(request: Request) -> dict[str, Path]:
    folder: Path = request.app.state.examples_dir
    return {p.stem: p for p in sorted(folder.glob("*.json"))} if folder.is_dir() else {}


@router.get("/examples", response_model=list[ExampleItem])
async def list_examples(request: Request) -> list[dict[str, Any]]:
    """Names, titles, descriptions and analyses of the example specs: ``analysis`` is ``"forward"``,
    ``"inverse"`` or ``"dynamic"`` (a dynamic example runs with ``POST /api/simulate``, not ``/api/solve``)."""
    out = []
    for name, path in _examples(request).items():
        data = json.loads(path.read_text())
        out.append({"name": name, "title": str(data.get("name", name)),
                    "description": str(data.get("description") or "").split("\n")[0][:300],
                    "analysis": str(data.get("analysis") or "forward")})
    return out


@router.get("/examples/{name}", responses=error_responses(404))
async def get_example(name: str, request: Request) -> dict[str, Any]:
    """One example spec."""
    path = _examples(request).get(name)
    if path is None:
        raise not_found(f"no example named {name!r}")
    data: dict[str, Any] = json.loads(path.read_text())
    return data
