"""Python client for landmark-registry: generated gRPC stubs (``landmark.v1``) and a
small typed helper.

>>> from landmark_registry_client import Client, Frame
>>> with Client.connect("127.0.0.1:50051") as client:
...     frame = Frame.from_dir("demo-out/frames/robot_b/kiosk_az045")
...     print(client.query(frame, k=3))
...     print(client.ingest_frame(frame, mode="auto", observation_id=frame.content_id()))

The raw stubs and messages: ``registry_pb2`` / ``spatiogram_pb2`` /
``registry_pb2_grpc`` here, and ``client.stub`` / ``client.admin`` on a Client.
"""

from ._pb.landmark.v1 import registry_pb2, registry_pb2_grpc, spatiogram_pb2
from .client import Client, Watch, assign, spatiogram
from .errors import RegistryError, field_violations, status_code
from .frame import Camera, Frame, Pose, Window
from .models import (Aspect, AspectResult, AutoCandidate, AutoDecision, BuildResult, Comparison, CreateResult, Event,
                     FieldWarning, IngestResult, Landmark, LandmarkSummary, Match, Matches)
from .png import decode_png, encode_png, png_from_array

__version__ = "0.1.0"

__all__ = [
    "Aspect", "AspectResult", "AutoCandidate", "AutoDecision", "BuildResult", "Camera", "Client", "Comparison", "CreateResult",
    "Event", "FieldWarning", "Frame", "IngestResult", "Landmark", "LandmarkSummary", "Match",
    "Matches", "Pose", "RegistryError", "Watch", "Window", "assign", "decode_png",
    "encode_png", "field_violations", "png_from_array", "registry_pb2", "registry_pb2_grpc",
    "spatiogram", "spatiogram_pb2", "status_code",
]
