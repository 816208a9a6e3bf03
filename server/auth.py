"""Authentication for a shared server (docs/security.md "Authentication").

    install(app, settings)             the middleware and /api/auth/* (when `auth` is on)
    hash_password(p) / verify_password(hash, p)     argon2id (argon2-cffi)
    add_user(storage, name, password)  new_token(storage, user, label) -> the token, once
    revision_author(given)             the author a revision records for this request

With `auth` on, every route but the editor's static files and `POST /api/auth/login`
needs credentials: an API token in `Authorization: Bearer <token>` (the CLI and scripts),
or the session cookie the login sets (the editor). Without them: 401 and a structured
error. Tokens and sessions are random 256-bit strings; the database keeps only their
SHA-256 digests, so a copy of it lets nobody in. Passwords are kept as argon2id hashes.

The user of the request is kept in a context variable for the handlers: a revision's
author is the user, followed by `/` and the author the request gave (an editor page's
name, so that each page keeps its own undo history), e.g. `alice/editor-3k9x2a`.
"""

from __future__ import annotations

import hashlib
import re
import secrets
from contextvars import ContextVar
from datetime import UTC, datetime, timedelta
from typing import Annotated

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError
from fastapi import APIRouter, FastAPI, Request, Response
from pydantic import BaseModel, ConfigDict, Field
from starlette.types import ASGIApp, Receive, Scope, Send

from .errors import ERROR_RESPONSES, ApiError
from .guard import deny, error_body
from .settings import Settings
from .storage import Storage
from .wire import ErrorBody

COOKIE = "dualflow_session"
USER_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_.-]{0,63}$")
MIN_PASSWORD = 8
# Paths open without credentials: the login itself; everything outside /api, /viser,
# /docs, /redoc and /openapi.json is the editor's static files (the login page is one).
OPEN_PATHS = frozenset({"/api/auth/login"})
PROTECTED_PREFIXES = ("/api", "/viser", "/docs", "/redoc", "/openapi")

_hasher = PasswordHasher()  # argon2id with argon2-cffi's current defaults (RFC 9106 low-memory)
# a valid hash of no one's password: a login for an unknown user costs the same time
_DUMMY_HASH = _hasher.hash(secrets.token_urlsafe(16))

_user: ContextVar[str | None] = ContextVar("dualflow_user", default=None)


def hash_password(password: str) -> str:
    return _hasher.hash(password)


def verify_password(password_hash: str, password: str) -> bool:
    try:
        return _hasher.verify(password_hash, password)
    except (VerificationError, InvalidHashError):
        return False


def digest(secret: str) -> str:
    return hashlib.sha256(secret.encode()).hexdigest()


def _now() -> datetime:
    return datetime.now(UTC)


def _iso(t: datetime) -> str:
    return t.isoformat(timespec="microseconds")


def check_user_name(name: str) -> None:
    if not USER_NAME.match(name):
        raise ValueError(
            f"user name {name!r}: a letter, then up to 63 letters, digits, '_', '.' or '-'"
        )


def add_user(storage: Storage, name: str, password: str) -> bool:
    """Add a user (or set a new password); whether the user is new."""
    check_user_name(name)
    if len(password) < MIN_PASSWORD:
        raise ValueError(f"the password must have at least {MIN_PASSWORD} characters")
    return storage.set_user(name, hash_password(password))


def new_token(storage: Storage, user: str, label: str | None = None) -> str:
    """A new API token of `user` (shown once: only its digest is stored)."""
    if storage.user_password(user) is None:
        raise ValueError(f"there is no user {user!r} (dualflow user add {user})")
    token = "dft_" + secrets.token_urlsafe(32)
    storage.add_credential(digest(token), "token", user, label, None)
    return token


def login(storage: Storage, name: str, password: str, hours: float) -> str | None:
    """A new session for a right name and password, else None (same cost either way)."""
    stored = storage.user_password(name)
    if not verify_password(stored or _DUMMY_HASH, password) or stored is None:
        return None
    session = secrets.token_urlsafe(32)
    expires = _iso(_now() + timedelta(hours=hours))
    storage.add_credential(digest(session), "session", name, None, expires)
    return session


def user_of(storage: Storage, scope: Scope) -> str | None:
    """The user a request's credentials name: its bearer token, else its session cookie."""
    now = _iso(_now())
    for key, value in scope.get("headers", ()):
        if key == b"authorization":
            scheme, _, token = value.decode("latin-1").partition(" ")
            if scheme.lower() == "bearer" and token.strip():
                return storage.credential_user(digest(token.strip()), "token", now)
            return None
    session = session_of(scope)
    if session is not None:
        return storage.credential_user(digest(session), "session", now)
    return None


def session_of(scope: Scope) -> str | None:
    for key, value in scope.get("headers", ()):
        if key == b"cookie":
            for part in value.decode("latin-1").split(";"):
                name, _, v = part.strip().partition("=")
                if name == COOKIE and v:
                    return v
    return None


def current_user() -> str | None:
    """The authenticated user of the request being handled (None with auth off)."""
    return _user.get()


def revision_author(given: str | None) -> str | None:
    """The author a revision records: the user, then `/` and the given author."""
    user = _user.get()
    if user is None:
        return given
    return user if not given or given == user else f"{user}/{given}"


def protected(path: str) -> bool:
    return path not in OPEN_PATHS and path.startswith(PROTECTED_PREFIXES)


class RequireAuth:
    """401 for a protected path without valid credentials; sets the request's user."""

    def __init__(self, app: ASGIApp, storage: Storage) -> None:
        self.app = app
        self.storage = storage

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket") or not protected(scope["path"]):
            await self.app(scope, receive, send)  # the login, the editor's static files
            return
        from starlette.concurrency import run_in_threadpool

        user = await run_in_threadpool(user_of, self.storage, scope)
        if user is None:
            body = error_body(
                401,
                "unauthenticated",
                "this server needs credentials: log in, or send an API token as "
                "'Authorization: Bearer <token>' (dualflow token new USER)",
                rule="auth",
            )
            await deny(scope, receive, send, 401, body)
            return
        token = _user.set(user)
        try:
            await self.app(scope, receive, send)
        finally:
            _user.reset(token)


# --------------------------------------------------------------------------------------
# /api/auth


class LoginRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")

    user: Annotated[str, Field(min_length=1, max_length=64)]
    password: Annotated[str, Field(min_length=1, max_length=1024)]


class Me(BaseModel):
    user: str | None = Field(description="the logged-in user; null when auth is off")
    auth: bool = Field(description="whether this server requires authentication")


router = APIRouter(
    prefix="/api/auth",
    tags=["auth"],
    responses={
        **ERROR_RESPONSES,
        401: {"model": ErrorBody, "description": "Wrong user name or password, or no login"},
    },
)


@router.post("/login", operation_id="login", summary="Log in: sets the session cookie")
def post_login(request: Request, body: LoginRequest, response: Response) -> Me:
    settings: Settings = request.app.state.settings
    if not settings.auth:
        raise ApiError(409, "auth_off", "this server does not require a login", rule="auth")
    storage: Storage = request.app.state.storage
    session = login(storage, body.user, body.password, settings.session_hours)
    if session is None:
        raise ApiError(401, "login_failed", "wrong user name or password", rule="auth")
    response.set_cookie(
        COOKIE,
        session,
        max_age=int(settings.session_hours * 3600),
        path="/",
        httponly=True,
        samesite="strict",
        secure=settings.secure_cookie,
    )
    return Me(user=body.user, auth=True)


@router.post("/logout", operation_id="logout", summary="Log out: ends the session")
def post_logout(request: Request, response: Response) -> Me:
    session = session_of(request.scope)
    if session is not None:
        storage: Storage = request.app.state.storage
        storage.delete_credential(digest(session))
    response.delete_cookie(COOKIE, path="/", httponly=True, samesite="strict")
    return Me(user=None, auth=True)


@router.get("/me", operation_id="getMe", summary="Who is logged in")
def get_me(request: Request) -> Me:
    return Me(user=current_user(), auth=request.app.state.settings.auth)


def install(app: FastAPI, settings: Settings, storage: Storage) -> None:
    """/api/auth/me always (the editor asks it); the rest and the middleware with auth on.
    Add before the guard, so that a foreign Host is refused (403) before credentials."""
    app.include_router(router)
    if settings.auth:
        app.add_middleware(RequireAuth, storage=storage)
