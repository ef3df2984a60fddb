"""One exception type for everything the service (or the connection) refuses."""

from __future__ import annotations

from typing import Any, Iterable, Mapping, Sequence

import grpc

from . import _wire

STATUS_DETAILS_KEY = "grpc-status-details-bin"

_HINTS = {
    grpc.StatusCode.UNAVAILABLE: (
        "check the address and port, that `landmark-registry serve` is running, and "
        "the scheme: https:// (or ca=...) for a TLS server, plain host:port otherwise"),
    grpc.StatusCode.UNAUTHENTICATED: (
        "send an API key (api_key=... or LANDMARK_API_KEY)"),
    grpc.StatusCode.DEADLINE_EXCEEDED: (
        "the call took longer than its timeout; raise timeout=... (raw stereo frames on "
        "a debug build are slow)"),
}


def status_code(name: str | int | grpc.StatusCode) -> grpc.StatusCode:
    """A StatusCode from any spelling: ``"INVALID_ARGUMENT"`` (what the IngestFrames
    stream reports), ``"InvalidArgument"`` (older servers), ``"invalid_argument"``
    (REST), or 3."""
    if isinstance(name, grpc.StatusCode):
        return name
    if isinstance(name, int):
        for code in grpc.StatusCode:
            if code.value[0] == name:
                return code
        return grpc.StatusCode.UNKNOWN
    key = name.replace("_", "").replace("-", "").lower()
    for code in grpc.StatusCode:
        if code.name.replace("_", "").lower() == key:
            return code
    return grpc.StatusCode.UNKNOWN


def field_violations(trailing_metadata: Iterable[tuple[str, Any]] | None) -> list[tuple[str, str]]:
    """(field, description) pairs from the google.rpc.BadRequest details in a
    ``grpc-status-details-bin`` trailer; [] when there is none or it does not parse."""
    out: list[tuple[str, str]] = []
    for key, value in trailing_metadata or ():
        if key != STATUS_DETAILS_KEY:
            continue
        try:
            status = _wire.Status.FromString(value)
            for detail in status.details:
                if detail.type_url.rsplit("/", 1)[-1] == _wire.BAD_REQUEST_TYPE:
                    bad = _wire.BadRequest.FromString(detail.value)
                    out.extend((v.field, v.description) for v in bad.field_violations)
        except Exception:  # a malformed trailer must not hide the error itself
            continue
    return out


class RegistryError(Exception):
    """A refused call: the gRPC ``code``, the server's ``message``, and the input
    ``field`` at fault when the server named one (its BadRequest detail).

    ``violations`` has every (field, description) pair; ``request_id`` is the
    server's ``x-request-id`` for this call (it is on the server's log lines).
    """

    code: grpc.StatusCode
    message: str
    field: str | None
    violations: list[tuple[str, str]]
    details: dict[str, str]
    request_id: str | None

    def __init__(self, code: grpc.StatusCode, message: str, field: str | None = None,
                 violations: Sequence[tuple[str, str]] = (),
                 details: Mapping[str, str] | None = None, request_id: str | None = None):
        self.code = code
        self.message = message
        self.violations = list(violations)
        self.field = field if field is not None else (
            self.violations[0][0] if self.violations else None)
        self.details = dict(details or {})
        self.request_id = request_id
        super().__init__(str(self))

    @property
    def code_name(self) -> str:
        """``"INVALID_ARGUMENT"``, ``"NOT_FOUND"``, ..."""
        return self.code.name

    def __str__(self) -> str:
        text = f"{self.code.name}: {self.message}"
        if self.field:
            text += f" (field: {self.field})"
        hint = _HINTS.get(self.code)
        if self.code == grpc.StatusCode.UNAUTHENTICATED and "required" not in self.message:
            # a key was sent and refused: say so, not "send one"
            hint = "the key sent was refused: check it, and whether it was revoked or has expired"
        if hint:
            text += f" [{hint}]"
        return text

    def __repr__(self) -> str:
        return (f"RegistryError(code={self.code.name}, message={self.message!r}, "
                f"field={self.field!r})")

    @classmethod
    def from_rpc_error(cls, e: grpc.RpcError) -> "RegistryError":
        """From what grpcio raises (a grpc.Call); keeps the original as __cause__."""
        code = e.code() if hasattr(e, "code") else grpc.StatusCode.UNKNOWN
        message = e.details() if hasattr(e, "details") else str(e)
        trailing = _safe(e, "trailing_metadata")
        request_id = None
        for key, value in list(_safe(e, "initial_metadata")) + list(trailing):
            if key == "x-request-id":
                request_id = value if isinstance(value, str) else value.decode()
        err = cls(code or grpc.StatusCode.UNKNOWN, message or "", None,
                  field_violations(trailing), request_id=request_id)
        err.__cause__ = e
        return err

    @classmethod
    def from_stream_error(cls, error: Any) -> "RegistryError":
        """From a ``landmark.v1.Error`` (one frame of an IngestFrames stream)."""
        details = dict(error.details)
        return cls(status_code(error.code), error.message, details.get("field"),
                   details=details)


def _safe(call: Any, name: str) -> list:
    try:
        return list(getattr(call, name)() or ())
    except Exception:
        return []
