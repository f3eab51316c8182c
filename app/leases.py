"""The operator lease: one client holds control at a time; everyone else may read.

A client asks for control with :meth:`LeaseManager.acquire` and gets a random token; every command carries it.
The lease lapses ``timeout_s`` after the holder's last successful command (so a crashed client frees control), and
:meth:`LeaseManager.release` gives it back at once. Where the station listens beyond loopback it requires an
operator secret to hand out a lease (``--token`` or ``ARCSNAKE_TOKEN``).

Times are on the controller's clock (seconds). The manager is thread-safe.
"""

from __future__ import annotations

import hmac
import secrets
import threading
from collections.abc import Callable
from dataclasses import dataclass


class ControlError(Exception):
    """A command was refused; ``str(error)`` says, for people, what was wrong and what was expected.

    Attributes:
        status: the HTTP status the API answers with (4xx).
        code: a stable short code for programs.
    """

    status = 422
    code = "invalid"

    def __init__(self, message: str, *, status: int | None = None, code: str | None = None) -> None:
        super().__init__(message)
        if status is not None:
            self.status = status
        if code is not None:
            self.code = code


class LeaseError(ControlError):
    """No lease, a wrong or lapsed token (401), or a wrong operator secret (403)."""

    status = 401
    code = "no_lease"


class LeaseConflict(ControlError):
    """Another client holds control (409)."""

    status = 409
    code = "lease_held"


@dataclass(frozen=True)
class Lease:
    """The current lease: who holds it, its token, and when it was last used (controller clock, s)."""

    client_id: str
    token: str
    last_used: float


class LeaseManager:
    """Hands out and checks the single control lease.

    Args:
        clock: monotonic clock, seconds (the controller's, so tests can inject simulated time).
        timeout_s: a lease lapses this long after its last successful command.
        secret: operator secret required to acquire a lease, or ``None`` (loopback only).
    """

    def __init__(self, clock: Callable[[], float], *, timeout_s: float = 5.0, secret: str | None = None) -> None:
        if not timeout_s > 0:
            raise ValueError(f"lease timeout_s must be positive, got {timeout_s!r}")
        self._clock = clock
        self.timeout_s = float(timeout_s)
        self._secret = secret
        self._lease: Lease | None = None
        self._lock = threading.Lock()

    @property
    def requires_secret(self) -> bool:
        """Whether :meth:`acquire` needs the operator secret."""
        return self._secret is not None

    def _current(self, now: float) -> Lease | None:
        lease = self._lease
        if lease is not None and now - lease.last_used > self.timeout_s:
            self._lease = lease = None
        return lease

    def holder(self) -> str | None:
        """Id of the client holding control, or ``None``."""
        with self._lock:
            lease = self._current(self._clock())
            return lease.client_id if lease else None

    def acquire(self, client_id: str, secret: str | None = None) -> str:
        """Take control for ``client_id`` and return its token.

        Raises:
            LeaseError: the operator secret is required and missing or wrong (403).
            LeaseConflict: another lease is live (409); it lapses ``timeout_s`` after its last command.
        """
        if not isinstance(client_id, str) or not client_id.strip() or len(client_id) > 64:
            raise ControlError(f"client_id: expected a non-empty name of at most 64 characters, got {client_id!r}")
        if self._secret is not None and not (
            isinstance(secret, str) and hmac.compare_digest(secret.encode(), self._secret.encode())
        ):
            raise LeaseError(
                "this station listens beyond loopback: give the operator secret (the --token the station was "
                "started with, or ARCSNAKE_TOKEN) to obtain control",
                status=403,
                code="bad_secret",
            )
        with self._lock:
            now = self._clock()
            lease = self._current(now)
            if lease is not None:
                left = self.timeout_s - (now - lease.last_used)
                raise LeaseConflict(
                    f"control is held by {lease.client_id!r}; it is released by DELETE /control or lapses "
                    f"{left:.1f} s after its last command"
                )
            token = secrets.token_urlsafe(24)
            self._lease = Lease(client_id, token, now)
            return token

    def check(self, token: str | None) -> Lease:
        """Check that ``token`` holds the live lease (does not refresh it).

        Raises:
            LeaseError: no token, or not the live lease's token.
        """
        with self._lock:
            lease = self._current(self._clock())
            return self._check_locked(lease, token)

    @staticmethod
    def _check_locked(lease: Lease | None, token: str | None) -> Lease:
        if not token:
            raise LeaseError(
                "this command needs control: POST /api/v1/control for a token, then send "
                "'Authorization: Bearer <token>'"
            )
        if lease is None or not hmac.compare_digest(token.encode(), lease.token.encode()):
            raise LeaseError(
                "the token does not hold control (it was released, it lapsed after "
                "a few seconds without commands, or it is wrong): POST /api/v1/control for a new one"
            )
        return lease

    def touch(self, token: str) -> None:
        """Mark a successful command: the lease's lapse timer restarts (no-op for a token that is not live)."""
        with self._lock:
            lease = self._current(self._clock())
            if lease is not None and lease.token == token:
                self._lease = Lease(lease.client_id, lease.token, self._clock())

    def release(self, token: str | None) -> None:
        """Give control back.

        Raises:
            LeaseError: the token does not hold the live lease.
        """
        with self._lock:
            lease = self._current(self._clock())
            self._check_locked(lease, token)
            self._lease = None
