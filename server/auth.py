"""Bearer-token roles: ``robot`` (recordings, costmap, plan, stream), ``operator`` (ranking, deployments),
``admin`` (everything). A route declares the roles it admits with ``Annotated[str, Depends(allow(...))]``."""

from __future__ import annotations

import hmac

from fastapi import HTTPException, Request, WebSocket, status


def role_of(token: str | None, roles: dict[str, str]) -> str | None:
    if not token:
        return None
    for known, role in roles.items():  # constant-time compare against each
        if hmac.compare_digest(known.encode(), token.encode()):
            return role
    return None


def _bearer(header: str | None) -> str | None:
    if header and header[:7].lower() == "bearer ":
        return header[7:].strip()
    return None


def allow(*roles: str):
    """A dependency admitting ``admin`` and the given roles; returns the caller's role."""
    admitted = set(roles) | {"admin"}

    def check(request: Request) -> str:
        role = role_of(_bearer(request.headers.get("authorization")), request.app.state.settings.token_roles)
        if role is None:
            raise HTTPException(status.HTTP_401_UNAUTHORIZED, "a valid 'Authorization: Bearer TOKEN' is required",
                                headers={"WWW-Authenticate": "Bearer"})
        if role not in admitted:
            raise HTTPException(status.HTTP_403_FORBIDDEN, f"role {role!r} may not do this (needs one of "
                                                           f"{', '.join(sorted(admitted))})")
        return role
    return check


def websocket_role(ws: WebSocket, *roles: str) -> str | None:
    """The role of a WebSocket client (``token`` query parameter or Bearer header) if admitted, else None."""
    token = ws.query_params.get("token") or _bearer(ws.headers.get("authorization"))
    role = role_of(token, ws.app.state.settings.token_roles)
    return role if role in set(roles) | {"admin"} else None
