"""The typed helper over the generated gRPC stubs."""

from __future__ import annotations

import collections
import os
import queue
import threading
import warnings
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Mapping, Optional, Sequence, Union

import grpc
from google.protobuf import json_format
from google.protobuf.message import Message

from . import _wire
from ._pb.landmark.v1 import registry_pb2 as pb
from ._pb.landmark.v1 import registry_pb2_grpc as pb_grpc
from ._pb.landmark.v1 import spatiogram_pb2 as spb
from .errors import RegistryError
from .frame import Frame, Pose
from .models import (Aspect, AspectResult, BuildResult, Comparison, CreateResult, Event,
                     FieldWarning, IngestResult, Landmark, LandmarkSummary, Matches)

DEFAULT_SERVER = "http://127.0.0.1:50051"

SpatiogramLike = Union[spb.Spatiogram, BuildResult, Mapping[str, Any], Path]
"""A ``landmark.v1.Spatiogram`` (or a ``build_spatiogram`` result), its JSON shape as
a dict (SPEC §8), or a Path to a JSON file of it."""

_PROVENANCE = tuple(pb.Provenance.DESCRIPTOR.fields_by_name)
"""robot_id, sensor_id, pose, captured_at: flat in meta.json, in REST bodies and in
this client's keywords; one ``Provenance`` message in a gRPC request."""

Probe = Union[Frame, SpatiogramLike, str]
"""What a query or compare takes: a Frame, a spatiogram (see SpatiogramLike), or a
path (str / Path) to a frame directory or a spatiogram JSON file."""


# ---- one generic mapping from Python values to request messages -----------------------

def assign(msg: Message, name: str, value: Any) -> None:
    """Set field ``name`` of ``msg`` from a Python value: scalars as is, a message or
    anything with ``to_proto()`` for message fields, a dict for message fields (field
    by field, recursively), lists for repeated fields. Unknown names raise TypeError,
    so a typo is not silently dropped; new proto fields work after regenerating the
    stubs without a change here."""
    fd = msg.DESCRIPTOR.fields_by_name.get(name)
    if fd is None:
        known = ", ".join(sorted(msg.DESCRIPTOR.fields_by_name))
        raise TypeError(
            f"{msg.DESCRIPTOR.full_name} has no field {name!r} (it has: {known}); if the proto "
            "has it now, regenerate the stubs with clients/python/generate.sh")
    if value is None:
        return
    is_message = fd.message_type is not None
    repeated = _is_repeated(fd)
    if repeated and is_message and fd.message_type.GetOptions().map_entry:
        getattr(msg, name).update(value)
    elif repeated and is_message:
        target = getattr(msg, name)
        for item in value:
            _fill(target.add(), item)
    elif repeated:
        getattr(msg, name).extend(list(value))
    elif is_message:
        _fill(getattr(msg, name), value)
        if not value and isinstance(value, Mapping):
            getattr(msg, name).SetInParent()
    else:
        setattr(msg, name, value)


def _is_repeated(fd: Any) -> bool:
    is_repeated = getattr(fd, "is_repeated", None)  # protobuf >= 5.x (label is deprecated)
    if is_repeated is not None:
        return bool(is_repeated)
    return fd.label == fd.LABEL_REPEATED


def _fill(target: Message, value: Any) -> None:
    if target.DESCRIPTOR.full_name == "landmark.v1.Pose" and not isinstance(value, Message):
        value = Pose.of(value)
    if hasattr(value, "to_proto"):
        value = value.to_proto()
    if isinstance(value, Message):
        target.CopyFrom(value)
    elif isinstance(value, Mapping):
        for k, v in value.items():
            assign(target, k, v)
    else:
        raise TypeError(f"{target.DESCRIPTOR.full_name}: expected a message or a dict, "
                        f"got {type(value).__name__}")


def _request(cls: type, fields: Mapping[str, Any], meta: Mapping[str, Any] | None = None,
             skip: Sequence[str] = ()) -> Message:
    """``cls`` built from ``fields`` (None = absent); keys of ``meta`` (a frame's
    meta.json) that the message has fill the fields not given. A request with a
    ``provenance`` takes its fields flat as well (``robot_id=...``, as meta.json has
    them), or whole as ``provenance=``."""
    msg = cls()
    names = set(cls.DESCRIPTOR.fields_by_name)
    merged = dict(fields)
    nested = "provenance" in names
    if nested and merged.get("provenance") is None:
        names.update(_PROVENANCE)
    for key, value in (meta or {}).items():
        if key in names and key not in skip and merged.get(key) is None:
            merged[key] = value
    if nested:
        flat = {k: merged.pop(k) for k in _PROVENANCE if k in merged}
        flat = {k: v for k, v in flat.items() if v is not None}
        if flat and merged.get("provenance") is not None:
            raise TypeError("give the provenance as provenance= or as its fields "
                            f"({', '.join(_PROVENANCE)}), not both")
        if flat:
            merged["provenance"] = flat
    for key, value in merged.items():
        assign(msg, key, value)
    return msg


def spatiogram(value: SpatiogramLike) -> spb.Spatiogram:
    """A ``landmark.v1.Spatiogram`` from a message, its JSON dict, or a JSON file."""
    if isinstance(value, spb.Spatiogram):
        return value
    if isinstance(value, BuildResult):
        return value.spatiogram
    if isinstance(value, (str, os.PathLike)):
        import json

        value = json.loads(Path(value).read_text())
    if isinstance(value, Mapping):
        return json_format.ParseDict(value, spb.Spatiogram())
    raise TypeError(f"expected a Spatiogram, a dict or a JSON path, got {type(value).__name__}")


# ---- connection ---------------------------------------------------------------------

class _CallDetails(collections.namedtuple(
        "_CallDetails", ("method", "timeout", "metadata", "credentials", "wait_for_ready",
                         "compression")), grpc.ClientCallDetails):
    pass


class _MetadataInterceptor(grpc.UnaryUnaryClientInterceptor, grpc.UnaryStreamClientInterceptor,
                           grpc.StreamUnaryClientInterceptor, grpc.StreamStreamClientInterceptor):
    """Adds fixed metadata (the API key) to every call, so the raw stubs
    (``client.stub``, ``client.admin``) are authenticated too."""

    def __init__(self, pairs: Sequence[tuple[str, str]]):
        self._pairs = list(pairs)

    def _details(self, d: Any) -> _CallDetails:
        return _CallDetails(d.method, d.timeout, list(d.metadata or ()) + self._pairs,
                            d.credentials, getattr(d, "wait_for_ready", None),
                            getattr(d, "compression", None))

    def intercept_unary_unary(self, continuation, client_call_details, request):
        return continuation(self._details(client_call_details), request)

    def intercept_unary_stream(self, continuation, client_call_details, request):
        return continuation(self._details(client_call_details), request)

    def intercept_stream_unary(self, continuation, client_call_details, request_iterator):
        return continuation(self._details(client_call_details), request_iterator)

    def intercept_stream_stream(self, continuation, client_call_details, request_iterator):
        return continuation(self._details(client_call_details), request_iterator)


def _pem(name: str, value: Union[str, bytes, os.PathLike, None]) -> Optional[bytes]:
    if value is None:
        return None
    if isinstance(value, bytes):
        return value
    if isinstance(value, str) and value.lstrip().startswith("-----BEGIN"):
        return value.encode()
    try:
        return Path(value).read_bytes()
    except OSError as e:
        raise FileNotFoundError(f"{name}: cannot read {value}: {e.strerror}") from None


def _split_address(address: str) -> tuple[str, Optional[bool]]:
    for scheme, tls in (("http://", False), ("https://", True), ("grpc://", False),
                        ("grpcs://", True)):
        if address.startswith(scheme):
            return address[len(scheme):].rstrip("/"), tls
    return address, None


class Client:
    """A connection to a landmark-registry server (gRPC).

    >>> with Client.connect("127.0.0.1:50051", api_key="lmk_...") as c:
    ...     for m in c.query(Frame.from_dir("frames/kiosk_az045"), k=3):
    ...         print(m.label, m.similarity, m.yaw_deg)

    Every method raises :class:`RegistryError` when the server refuses a call.
    Keyword arguments not in a method's signature are set on the request message
    by name (``**fields``), so fields added to the proto are usable as soon as the
    stubs are regenerated.
    """

    def __init__(self, channel: grpc.Channel, *, timeout: Optional[float] = 60.0,
                 target: str = ""):
        self.channel = channel
        self.timeout = timeout
        self.target = target
        self.stub = pb_grpc.LandmarkRegistryStub(channel)
        self.admin = pb_grpc.LandmarkAdminStub(channel)
        self._health = channel.unary_unary(
            "/grpc.health.v1.Health/Check",
            request_serializer=_wire.HealthCheckRequest.SerializeToString,
            response_deserializer=_wire.HealthCheckResponse.FromString)

    @classmethod
    def connect(cls, address: Optional[str] = None, api_key: Optional[str] = None, *,
                ca: Union[str, bytes, os.PathLike, None] = None,
                client_cert: Union[str, bytes, os.PathLike, None] = None,
                client_key: Union[str, bytes, os.PathLike, None] = None,
                server_name: Optional[str] = None, timeout: Optional[float] = 60.0,
                wait: Optional[float] = None,
                options: Sequence[tuple[str, Any]] = ()) -> "Client":
        """Open a channel to ``address`` (``host:port``, ``http://host:port`` for
        plaintext, ``https://host:port`` for TLS; default ``$LANDMARK_SERVER`` or
        ``http://127.0.0.1:50051``).

        - ``api_key``: sent as ``authorization: Bearer <key>`` on every call
          (default ``$LANDMARK_API_KEY``; ``""`` sends none).
        - TLS: ``https://`` or any of ``ca`` (PEM path or bytes; default: the system
          roots), ``client_cert`` + ``client_key`` (mTLS). ``server_name``
          overrides the name checked against the server certificate (e.g. connect
          to 127.0.0.1 with a certificate for ``localhost``).
        - ``timeout``: the default deadline of unary calls, seconds (None: none).
        - ``wait``: if set, block up to that many seconds until the channel is
          connected, else raise RegistryError(UNAVAILABLE).
        """
        address = address or os.environ.get("LANDMARK_SERVER") or DEFAULT_SERVER
        if api_key is None:
            api_key = os.environ.get("LANDMARK_API_KEY") or None
        target, tls = _split_address(address)
        wants_tls = any(v is not None for v in (ca, client_cert, client_key))
        if tls is False and wants_tls:
            raise ValueError(f"{address}: http:// is plaintext, but TLS files were given; "
                             "use https:// or host:port")
        if (client_cert is None) != (client_key is None):
            raise ValueError("client_cert and client_key go together")
        opts = [("grpc.max_receive_message_length", 64 * 1024 * 1024),
                ("grpc.primary_user_agent", "landmark-registry-client-python")]
        if server_name:
            opts.append(("grpc.ssl_target_name_override", server_name))
        opts.extend(options)
        if tls or wants_tls:
            creds = grpc.ssl_channel_credentials(
                root_certificates=_pem("ca", ca), private_key=_pem("client_key", client_key),
                certificate_chain=_pem("client_cert", client_cert))
            channel = grpc.secure_channel(target, creds, options=opts)
        else:
            channel = grpc.insecure_channel(target, options=opts)
        if api_key:
            channel = grpc.intercept_channel(
                channel, _MetadataInterceptor([("authorization", f"Bearer {api_key}")]))
        client = cls(channel, timeout=timeout, target=address)
        if wait is not None:
            client.wait_ready(wait)
        return client

    def wait_ready(self, timeout: float) -> None:
        """Block until the channel is connected (RegistryError UNAVAILABLE if not
        within ``timeout`` seconds)."""
        try:
            grpc.channel_ready_future(self.channel).result(timeout=timeout)
        except grpc.FutureTimeoutError:
            raise RegistryError(
                grpc.StatusCode.UNAVAILABLE,
                f"could not connect to {self.target or 'the server'} within {timeout:g} s") from None

    def close(self) -> None:
        self.channel.close()

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def _call(self, method: Callable[..., Any], request: Any, timeout: Optional[float] = None,
              **kw: Any) -> Any:
        try:
            return method(request, timeout=timeout if timeout is not None else self.timeout, **kw)
        except grpc.RpcError as e:
            raise RegistryError.from_rpc_error(e) from e

    # ---- frames -----------------------------------------------------------------

    def build_spatiogram(self, frame: Union[Frame, str, os.PathLike], *,
                         timeout: Optional[float] = None) -> BuildResult:
        """The frame's spatiogram, computed by the server, and what the frame warned
        of; nothing is stored."""
        frame = _frame(frame)
        r = self._call(self.stub.BuildSpatiogram,
                       pb.BuildSpatiogramRequest(frame=frame.to_proto()), timeout)
        return BuildResult(r.spatiogram, FieldWarning.all_of(r), r)

    def ingest_frame(self, frame: Union[Frame, str, os.PathLike], *,
                     robot_id: Optional[str] = None, sensor_id: Optional[str] = None,
                     mode: Optional[str] = None, landmark_id: Optional[str] = None,
                     label: Optional[str] = None, view_yaw_deg: Optional[float] = None,
                     observation_id: Optional[str] = None,
                     pose: Union[Pose, Mapping[str, Any], None] = None,
                     captured_at: Optional[str] = None, timeout: Optional[float] = None,
                     **fields: Any) -> IngestResult:
        """Ingest a frame (gRPC IngestFrame). ``mode``: ``"create"`` (a new
        landmark), ``"fuse"`` (into ``landmark_id``) or ``"auto"`` (the best match
        when the evidence is enough, else create; the server's default; the
        result's ``decision`` says why). ``observation_id`` (unique per robot) makes it idempotent: a retry
        returns the first result. Arguments not given come from ``frame.meta``
        (a frame directory's meta.json); a robot key fills in ``robot_id``."""
        frame = _frame(frame)
        request = self._ingest_request(frame, dict(
            robot_id=robot_id, sensor_id=sensor_id, mode=mode, landmark_id=landmark_id,
            label=label, view_yaw_deg=view_yaw_deg, observation_id=observation_id, pose=pose,
            captured_at=captured_at, **fields))
        return IngestResult.from_proto(self._call(self.stub.IngestFrame, request, timeout))

    def _ingest_request(self, frame: Frame, fields: Mapping[str, Any]) -> Any:
        request = _request(pb.IngestFrameRequest, fields, frame.meta, skip=("frame",))
        request.frame.CopyFrom(frame.to_proto())
        return request

    def ingest_frames(self, frames: Iterable[Union[Frame, tuple[Frame, Mapping[str, Any]]]], *,
                      timeout: Optional[float] = None
                      ) -> list[Union[IngestResult, RegistryError]]:
        """Several frames on one stream (gRPC IngestFrames): one result per frame, in
        order; a frame the server refused is a RegistryError in the list (not
        raised). Items are Frames or (Frame, {ingest_frame keyword: value})."""

        def requests() -> Iterator[Any]:
            for item in frames:
                frame, fields = item if isinstance(item, tuple) else (item, {})
                yield self._ingest_request(_frame(frame), fields)

        response = self._call(self.stub.IngestFrames, requests(), timeout)
        return [IngestResult.from_proto(r.ok) if r.WhichOneof("outcome") == "ok"
                else RegistryError.from_stream_error(r.error) for r in response.results]

    # ---- prebuilt spatiograms ---------------------------------------------------

    def create_landmark(self, spatiogram_: SpatiogramLike, *, label: Optional[str] = None,
                        robot_id: Optional[str] = None, sensor_id: Optional[str] = None,
                        view_yaw_deg: Optional[float] = None,
                        observation_id: Optional[str] = None,
                        pose: Union[Pose, Mapping[str, Any], None] = None,
                        captured_at: Optional[str] = None, timeout: Optional[float] = None,
                        **fields: Any) -> CreateResult:
        """A new landmark from a spatiogram (its first aspect)."""
        request = _request(pb.CreateLandmarkRequest, dict(
            spatiogram=spatiogram(spatiogram_), label=label, robot_id=robot_id,
            sensor_id=sensor_id, view_yaw_deg=view_yaw_deg, observation_id=observation_id,
            pose=pose, captured_at=captured_at, **fields))
        r = self._call(self.stub.CreateLandmark, request, timeout)
        return CreateResult(r.landmark_id, r.aspect_id, r)

    def add_aspect(self, landmark_id: str, spatiogram_: SpatiogramLike, *,
                   robot_id: Optional[str] = None, sensor_id: Optional[str] = None,
                   view_yaw_deg: Optional[float] = None, observation_id: Optional[str] = None,
                   pose: Union[Pose, Mapping[str, Any], None] = None,
                   captured_at: Optional[str] = None, timeout: Optional[float] = None,
                   **fields: Any) -> AspectResult:
        """Fuse a spatiogram into a landmark as a new aspect; without
        ``view_yaw_deg`` (or a pose) the server estimates the view's yaw."""
        request = _request(pb.AddAspectRequest, dict(
            landmark_id=landmark_id, spatiogram=spatiogram(spatiogram_), robot_id=robot_id,
            sensor_id=sensor_id, view_yaw_deg=view_yaw_deg, observation_id=observation_id,
            pose=pose, captured_at=captured_at, **fields))
        r = self._call(self.stub.AddAspect, request, timeout)
        return AspectResult(r.landmark_id, r.aspect_id, r.view_yaw_deg, r.yaw_source, r)

    # ---- search -----------------------------------------------------------------

    def query(self, probe: Probe, *, k: Optional[int] = None,
              min_similarity: Optional[float] = None, estimate_yaw: Optional[bool] = None,
              measure: Optional[str] = None,
              filter: Union[Mapping[str, Any], Message, None] = None,
              origin_search: Optional[bool] = None, exact: Optional[bool] = None,
              timeout: Optional[float] = None, **fields: Any) -> Matches:
        """The top-``k`` landmarks most similar to ``probe`` (a Frame, a spatiogram,
        or a path to a frame directory / spatiogram JSON), best first, each with the
        estimated yaw of the probe's view. ``min_similarity`` keeps only matches at
        or above it; ``filter``: ``{"robot_id", "sensor_id", "label", "since",
        "until"}``; ``exact=True`` returns exactly what scoring every landmark would
        (slower). A Frame's meta (k, filter, ...) fills arguments not given. The
        list also carries ``measure``, ``exact`` and the frame's ``warnings``."""
        probe = _probe(probe)
        meta = probe.meta if isinstance(probe, Frame) else None
        request = _request(pb.QueryRequest, dict(
            k=k, min_similarity=min_similarity, estimate_yaw=estimate_yaw, measure=measure,
            filter=filter, origin_search=origin_search, exact=exact, **fields), meta,
            skip=("frame", "spatiogram"))
        if isinstance(probe, Frame):
            request.frame.CopyFrom(probe.to_proto())
        else:
            request.spatiogram.CopyFrom(probe)
        return Matches(self._call(self.stub.Query, request, timeout))

    def compare(self, a: Union[str, Landmark, SpatiogramLike], b: Union[str, Landmark, SpatiogramLike],
                *, estimate_yaw: Optional[bool] = None, timeout: Optional[float] = None,
                **fields: Any) -> Comparison:
        """Similarity between two landmarks or spatiograms (a str is a landmark id,
        a Landmark its id, a Path a spatiogram JSON file), with the yaw search: ``a``
        is the query and ``b`` the reference, so ``yaw_deg`` is a's view of b, as
        ``query(a)`` would estimate it (swapping them negates it)."""
        request = _request(pb.CompareRequest, dict(estimate_yaw=estimate_yaw, **fields))
        request.a.CopyFrom(_ref(a))
        request.b.CopyFrom(_ref(b))
        r = self._call(self.stub.Compare, request, timeout)
        return Comparison(r.similarity, r.normalized_similarity, r.yaw_deg,
                          [(p.yaw_deg, p.similarity) for p in r.curve],
                          r.colour_weighted_similarity, r.measure, r)

    # ---- reading ----------------------------------------------------------------

    def get_landmark(self, landmark_id: str, *, timeout: Optional[float] = None) -> Landmark:
        r = self._call(self.stub.GetLandmark, pb.GetLandmarkRequest(landmark_id=landmark_id),
                       timeout)
        return Landmark(r.landmark_id, r.label, r.aspects, r.updated_at, r.spatiogram,
                        version=r.version, created_at=r.created_at,
                        position=tuple(r.position) if r.position else None, raw=r)

    def list_landmarks(self, *, page_size: Optional[int] = None, limit: Optional[int] = None,
                       timeout: Optional[float] = None, **fields: Any) -> Iterator[LandmarkSummary]:
        """Every landmark (or the first ``limit``), fetching pages of ``page_size``
        (default: the server's) and following the cursors."""
        for n, item in enumerate(self._pages(
                self.stub.ListLandmarks, pb.ListLandmarksRequest, "landmarks",
                dict(limit=page_size, **fields), timeout)):
            if limit is not None and n >= limit:
                return
            yield LandmarkSummary(item.landmark_id, item.label, item.aspects, item.updated_at, item)

    def list_aspects(self, landmark_id: str, *, page_size: Optional[int] = None,
                     timeout: Optional[float] = None) -> Iterator[Aspect]:
        """A landmark's aspects (views) with their provenance, following the cursors."""
        for a in self._pages(self.stub.ListAspects, pb.ListAspectsRequest, "aspects",
                             dict(landmark_id=landmark_id, limit=page_size), timeout):
            yield Aspect(a.aspect_id, a.robot_id, a.sensor_id, a.view_yaw_deg, a.yaw_source,
                         a.captured_at, a.points, a.observation_id,
                         a.pose if a.HasField("pose") else None, a)

    def _pages(self, method: Callable[..., Any], cls: type, items: str,
               fields: Mapping[str, Any], timeout: Optional[float]) -> Iterator[Any]:
        cursor = None
        while True:
            request = _request(cls, dict(fields, cursor=cursor))
            page = self._call(method, request, timeout)
            yield from getattr(page, items)
            cursor = page.next_cursor
            if not cursor:
                return

    def delete_landmark(self, landmark_id: str, *, timeout: Optional[float] = None) -> None:
        self._call(self.stub.DeleteLandmark, pb.DeleteLandmarkRequest(landmark_id=landmark_id),
                   timeout)

    # ---- curation (admin) -------------------------------------------------------
    # Each rebuilds the entries it touches and answers a retry of a change already
    # made with the state it left; the answer is a landmark.v1.CurationResponse
    # (landmarks, deleted_landmark_ids, yaw_deg, yaw_confidence).

    def delete_aspect(self, landmark_id: str, aspect_id: str, *,
                      timeout: Optional[float] = None) -> Any:
        return self._call(self.admin.DeleteAspect,
                          pb.DeleteAspectRequest(landmark_id=landmark_id, aspect_id=aspect_id),
                          timeout)

    def move_aspect(self, landmark_id: str, aspect_id: str, to_landmark_id: str = "", *,
                    label: Optional[str] = None, timeout: Optional[float] = None) -> Any:
        """Into ``to_landmark_id`` (its yaw estimated there), or a new landmark if empty."""
        request = pb.MoveAspectRequest(landmark_id=landmark_id, aspect_id=aspect_id,
                                       to_landmark_id=to_landmark_id)
        if label is not None:
            request.label = label
        return self._call(self.admin.MoveAspect, request, timeout)

    def merge_landmarks(self, landmark_id: str, from_landmark_id: str, *,
                        timeout: Optional[float] = None) -> Any:
        """``from_landmark_id``'s aspects join ``landmark_id``; its id becomes an alias."""
        return self._call(self.admin.MergeLandmarks,
                          pb.MergeLandmarksRequest(landmark_id=landmark_id,
                                                   from_landmark_id=from_landmark_id),
                          timeout)

    # ---- the change feed --------------------------------------------------------

    def watch(self, after: Optional[int] = None, *, ready_timeout: float = 30.0) -> "Watch":
        """The change feed (created / fused / deleted events) as an iterator.

        It returns once the server has subscribed, so a write made after ``watch()``
        returns is seen. ``after``: resume after that event sequence (pass
        ``watch.last_sequence`` of an earlier watch) when the stubs have
        ``WatchLandmarksRequest.after``; with older stubs (or servers) the feed
        starts at "now" (``Watch.replaying`` is False, with a warning) and events
        at or before ``after`` are still dropped client-side."""
        request = pb.WatchLandmarksRequest()
        fd = request.DESCRIPTOR.fields_by_name.get("after")
        replaying = False
        if after is not None:
            if fd is not None:
                setattr(request, "after", str(after) if fd.type == fd.TYPE_STRING else int(after))
                replaying = True
            else:
                warnings.warn("WatchLandmarksRequest has no `after` in these stubs: the feed "
                              "starts now and events since the given sequence are not "
                              "replayed (regenerate the stubs once the proto has it)",
                              RuntimeWarning, stacklevel=2)
        try:
            call = self.stub.WatchLandmarks(request)
        except grpc.RpcError as e:  # pragma: no cover - raised lazily in practice
            raise RegistryError.from_rpc_error(e) from e
        return Watch(call, after, replaying, ready_timeout)

    # ---- health -----------------------------------------------------------------

    def health(self, service: str = "", *, timeout: Optional[float] = None) -> str:
        """The standard gRPC health check: ``"SERVING"``, ``"NOT_SERVING"``, ...
        (``service=""`` is the server as a whole)."""
        r = self._call(self._health, _wire.HealthCheckRequest(service=service), timeout)
        return _wire.SERVING_STATUS.get(r.status, str(r.status))


_END = object()


class Watch(Iterator[Event]):
    """An open change feed. Iterate it (blocks for the next event), or ``get(timeout)``
    (None when nothing came in time). ``last_sequence`` is the last event's sequence,
    to resume with ``client.watch(after=...)``. ``close()`` (or ``with``) ends it."""

    def __init__(self, call: Any, after: Optional[int], replaying: bool, ready_timeout: float):
        self._call = call
        self.after = after
        self.replaying = replaying
        self.last_sequence = after
        self._queue: "queue.Queue[Any]" = queue.Queue()
        self._closed = False
        # The server subscribes before it sends the response headers: waiting for
        # them means nothing written from here on is missed.
        ready = threading.Event()
        threading.Thread(target=lambda: (call.initial_metadata(), ready.set()),
                         daemon=True).start()
        if not ready.wait(ready_timeout):
            call.cancel()
            raise RegistryError(grpc.StatusCode.DEADLINE_EXCEEDED,
                                f"the feed did not open within {ready_timeout:g} s")
        if call.done() and call.code() != grpc.StatusCode.OK:
            raise RegistryError.from_rpc_error(call)
        self._thread = threading.Thread(target=self._pump, daemon=True, name="landmark-watch")
        self._thread.start()

    def _pump(self) -> None:
        try:
            for message in self._call:
                if self.after is not None and message.sequence <= self.after:
                    continue  # already seen (a replay overlapping the caller's position)
                self._queue.put(Event.from_proto(message))
        except grpc.RpcError as e:
            if not (self._closed and e.code() == grpc.StatusCode.CANCELLED):
                self._queue.put(RegistryError.from_rpc_error(e))
        finally:
            self._queue.put(_END)

    def get(self, timeout: Optional[float] = None) -> Optional[Event]:
        """The next event, or None if none came within ``timeout`` seconds or the
        feed has ended; raises RegistryError if the feed failed."""
        try:
            item = self._queue.get(timeout=timeout)
        except queue.Empty:
            return None
        if item is _END:
            self._queue.put(_END)
            return None
        if isinstance(item, RegistryError):
            self._queue.put(_END)
            raise item
        self.last_sequence = item.sequence
        return item

    def __next__(self) -> Event:
        event = self.get()
        if event is None:
            raise StopIteration
        return event

    def __iter__(self) -> "Watch":
        return self

    def close(self) -> None:
        self._closed = True
        self._call.cancel()

    def __enter__(self) -> "Watch":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def _frame(value: Union[Frame, str, os.PathLike]) -> Frame:
    if isinstance(value, Frame):
        return value
    if isinstance(value, (str, os.PathLike)):
        return Frame.from_dir(value)
    raise TypeError(f"expected a Frame or a frame directory, got {type(value).__name__}")


def _probe(value: Probe) -> Union[Frame, spb.Spatiogram]:
    if isinstance(value, BuildResult):
        return value.spatiogram
    if isinstance(value, (Frame, spb.Spatiogram)):
        return value
    if isinstance(value, (str, os.PathLike)) and Path(value).is_dir():
        return Frame.from_dir(value)
    return spatiogram(value)  # type: ignore[arg-type]


def _ref(value: Union[str, Landmark, SpatiogramLike]) -> Any:
    if isinstance(value, Landmark):
        return pb.SpatiogramRef(landmark_id=value.landmark_id)
    if isinstance(value, str):
        return pb.SpatiogramRef(landmark_id=value)
    return pb.SpatiogramRef(spatiogram=spatiogram(value))
