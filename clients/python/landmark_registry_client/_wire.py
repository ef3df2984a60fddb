"""Wire-compatible copies of the few standard messages the client reads besides the
service's own: google.rpc.Status / BadRequest (the ``grpc-status-details-bin``
trailer) and grpc.health.v1 (the standard health service).

They live in a private descriptor pool, so they never clash with
googleapis-common-protos or grpcio-health-checking if an application loads those
too, and the package needs nothing beyond protobuf and grpcio.
"""

from __future__ import annotations

from google.protobuf import any_pb2, descriptor_pb2, descriptor_pool

try:  # protobuf >= 4.22
    from google.protobuf.message_factory import GetMessageClass as _message_class
except ImportError:  # pragma: no cover - older protobuf
    from google.protobuf import message_factory as _mf

    def _message_class(descriptor):  # type: ignore[misc]
        return _mf.MessageFactory(descriptor.file.pool).GetPrototype(descriptor)

_F = descriptor_pb2.FieldDescriptorProto


def _message(file: descriptor_pb2.FileDescriptorProto, name: str, *fields: tuple) -> None:
    m = file.message_type.add(name=name)
    for number, (fname, ftype, label, type_name) in enumerate(fields, start=1):
        f = m.field.add(name=fname, number=number, type=ftype, label=label)
        if type_name:
            f.type_name = type_name


_OPT, _REP = _F.LABEL_OPTIONAL, _F.LABEL_REPEATED

_pool = descriptor_pool.DescriptorPool()
_pool.AddSerializedFile(any_pb2.DESCRIPTOR.serialized_pb)

_rpc = descriptor_pb2.FileDescriptorProto(
    name="landmark_registry_client/google_rpc.proto", package="google.rpc", syntax="proto3",
    dependency=["google/protobuf/any.proto"])
_message(_rpc, "Status",
         ("code", _F.TYPE_INT32, _OPT, None),
         ("message", _F.TYPE_STRING, _OPT, None),
         ("details", _F.TYPE_MESSAGE, _REP, ".google.protobuf.Any"))
_message(_rpc, "FieldViolation",
         ("field", _F.TYPE_STRING, _OPT, None),
         ("description", _F.TYPE_STRING, _OPT, None))
_message(_rpc, "BadRequest",
         ("field_violations", _F.TYPE_MESSAGE, _REP, ".google.rpc.FieldViolation"))
_pool.Add(_rpc)

_health = descriptor_pb2.FileDescriptorProto(
    name="landmark_registry_client/grpc_health.proto", package="grpc.health.v1",
    syntax="proto3")
_message(_health, "HealthCheckRequest", ("service", _F.TYPE_STRING, _OPT, None))
_message(_health, "HealthCheckResponse", ("status", _F.TYPE_INT32, _OPT, None))
_pool.Add(_health)

Status = _message_class(_pool.FindMessageTypeByName("google.rpc.Status"))
BadRequest = _message_class(_pool.FindMessageTypeByName("google.rpc.BadRequest"))
HealthCheckRequest = _message_class(_pool.FindMessageTypeByName("grpc.health.v1.HealthCheckRequest"))
HealthCheckResponse = _message_class(_pool.FindMessageTypeByName("grpc.health.v1.HealthCheckResponse"))

BAD_REQUEST_TYPE = "google.rpc.BadRequest"
# grpc.health.v1.HealthCheckResponse.ServingStatus
SERVING_STATUS = {0: "UNKNOWN", 1: "SERVING", 2: "NOT_SERVING", 3: "SERVICE_UNKNOWN"}
