"""Error decoding, and the helper against an in-process fake server (grpcio only)."""

import threading
import unittest
import warnings
from concurrent import futures

import grpc

from landmark_registry_client import (Client, RegistryError, field_violations, registry_pb2 as pb,
                                      registry_pb2_grpc as pb_grpc, spatiogram_pb2 as spb,
                                      status_code)
from landmark_registry_client import _wire


def details_trailer(*violations, code=3, message="bad"):
    bad = _wire.BadRequest()
    for field, description in violations:
        v = bad.field_violations.add()
        v.field, v.description = field, description
    status = _wire.Status(code=code, message=message)
    for type_url, value in (("type.googleapis.com/google.rpc.BadRequest", bad.SerializeToString()),
                            # an unrelated detail type is skipped
                            ("type.googleapis.com/google.rpc.ErrorInfo", b"\x0a\x01x")):
        detail = status.details.add()
        detail.type_url, detail.value = type_url, value
    return ("grpc-status-details-bin", status.SerializeToString())


class DecodingTest(unittest.TestCase):
    def test_bad_request_violations(self):
        md = [("x-request-id", "abc"), details_trailer(("spatiogram.channels[0]", "cov: needs 6"),
                                                       ("mode", "unknown"))]
        self.assertEqual(field_violations(md), [("spatiogram.channels[0]", "cov: needs 6"),
                                                ("mode", "unknown")])
        self.assertEqual(field_violations(None), [])
        self.assertEqual(field_violations([("grpc-status-details-bin", b"\xff\xff garbage")]), [])

    def test_status_code_spellings(self):
        for name in ("INVALID_ARGUMENT", "InvalidArgument", "invalid_argument", 3):
            self.assertIs(status_code(name), grpc.StatusCode.INVALID_ARGUMENT)
        self.assertIs(status_code("NoSuchCode"), grpc.StatusCode.UNKNOWN)

    def test_stream_error(self):
        e = RegistryError.from_stream_error(pb.Error(code="AlreadyExists", message="used",
                                                     details={"field": "observation_id"}))
        self.assertIs(e.code, grpc.StatusCode.ALREADY_EXISTS)
        self.assertEqual((e.field, e.message), ("observation_id", "used"))

    def test_message_names_code_field_and_a_hint(self):
        e = RegistryError(grpc.StatusCode.INVALID_ARGUMENT, "mode: bad", "mode")
        self.assertEqual(str(e), "INVALID_ARGUMENT: mode: bad (field: mode)")
        u = RegistryError(grpc.StatusCode.UNAVAILABLE, "connection refused")
        self.assertIn("serve", str(u))


class FakeRegistry(pb_grpc.LandmarkRegistryServicer):
    """Answers like the server does, for the parts the helper maps."""

    def __init__(self):
        self.metadata = []
        self.subscribed = threading.Event()
        self.events = []
        self.lock = threading.Condition()

    def CreateLandmark(self, request, context):
        self.metadata.append(dict(context.invocation_metadata()))
        if not request.spatiogram.channels:
            context.set_trailing_metadata([details_trailer(("spatiogram.channels", "is empty"))])
            context.abort(grpc.StatusCode.INVALID_ARGUMENT, "spatiogram.channels: is empty")
        return pb.CreateLandmarkResponse(landmark_id="L1", aspect_id="A1")

    def GetLandmark(self, request, context):
        context.abort(grpc.StatusCode.NOT_FOUND, f"landmark {request.landmark_id} not found")

    def ListLandmarks(self, request, context):
        start = int(request.cursor or 0)
        items = [pb.LandmarkSummary(landmark_id=f"L{i}", label="x", aspects=1)
                 for i in range(start, min(start + request.limit, 5))]
        nxt = str(start + request.limit) if start + request.limit < 5 else ""
        return pb.ListLandmarksResponse(landmarks=items, next_cursor=nxt)

    def Query(self, request, context):
        m = pb.Match(landmark_id="L1", label="kiosk", similarity=0.8, yaw_deg=40.0)
        return pb.QueryResponse(matches=[m, pb.Match(landmark_id="L2", similarity=0.1)])

    def WatchLandmarks(self, request, context):
        context.send_initial_metadata([("x-fake", "subscribed")])
        self.subscribed.set()
        sent = 0
        while context.is_active():
            with self.lock:
                self.lock.wait_for(lambda: len(self.events) > sent, timeout=0.2)
                pending = self.events[sent:]
            for e in pending:
                yield e
                sent += 1

    def publish(self, event):
        with self.lock:
            self.events.append(event)
            self.lock.notify_all()


class FakeServerTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.fake = FakeRegistry()
        cls.server = grpc.server(futures.ThreadPoolExecutor(max_workers=4))
        pb_grpc.add_LandmarkRegistryServicer_to_server(cls.fake, cls.server)
        port = cls.server.add_insecure_port("127.0.0.1:0")
        cls.server.start()
        cls.address = f"127.0.0.1:{port}"

    @classmethod
    def tearDownClass(cls):
        cls.server.stop(None)

    def test_api_key_goes_as_bearer_metadata(self):
        with Client.connect(f"http://{self.address}", api_key="lmk_secret", wait=5) as c:
            c.create_landmark(spb.Spatiogram(scheme="rgY32", channels=[spb.Channel(name="r")]))
            # the raw stub shares the interceptor
            c.stub.CreateLandmark(pb.CreateLandmarkRequest(
                spatiogram=spb.Spatiogram(channels=[spb.Channel(name="r")])))
        self.assertEqual([m["authorization"] for m in self.fake.metadata[-2:]],
                         ["Bearer lmk_secret"] * 2)

    def test_bad_request_detail_becomes_the_field(self):
        with Client.connect(self.address, api_key="") as c:
            with self.assertRaises(RegistryError) as ctx:
                c.create_landmark({"scheme": "rgY32", "points": 10, "channels": []})
        e = ctx.exception
        self.assertIs(e.code, grpc.StatusCode.INVALID_ARGUMENT)
        self.assertEqual(e.field, "spatiogram.channels")
        self.assertIsInstance(e.__cause__, grpc.RpcError)
        with Client.connect(self.address) as c, self.assertRaises(RegistryError) as ctx:
            c.get_landmark("nope")
        self.assertIs(ctx.exception.code, grpc.StatusCode.NOT_FOUND)
        self.assertIsNone(ctx.exception.field)

    def test_listing_follows_cursors_and_query_maps_optionals(self):
        with Client.connect(self.address) as c:
            self.assertEqual([s.landmark_id for s in c.list_landmarks(page_size=2)],
                             ["L0", "L1", "L2", "L3", "L4"])
            self.assertEqual(len(list(c.list_landmarks(page_size=2, limit=3))), 3)
            top, other = c.query({"scheme": "rgY32", "points": 1, "channels": []}, k=2)
        self.assertEqual((top.label, top.yaw_deg, top.yaw_confidence), ("kiosk", 40.0, None))
        self.assertIsNone(other.yaw_deg)

    def test_watch_is_subscribed_when_it_returns(self):
        with Client.connect(self.address) as c:
            self.fake.publish(pb.LandmarkEvent(sequence=1, kind="created", landmark_id="old"))
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                w = c.watch(after=1)
            has_after = "after" in pb.WatchLandmarksRequest.DESCRIPTOR.fields_by_name
            self.assertEqual(w.replaying, has_after)
            self.assertEqual(bool(caught), not has_after)
            self.assertTrue(self.fake.subscribed.is_set())
            self.fake.publish(pb.LandmarkEvent(sequence=2, kind="fused", landmark_id="L1"))
            e = w.get(timeout=5)
            # sequence 1 (at or before `after`) is dropped client-side
            self.assertEqual((e.sequence, e.kind, e.landmark_id), (2, "fused", "L1"))
            self.assertEqual(w.last_sequence, 2)
            self.assertIsNone(w.get(timeout=0.1))
            w.close()
            self.assertIsNone(w.get(timeout=5))  # ended, not an error

    def test_unreachable_server_says_what_to_check(self):
        with self.assertRaises(RegistryError) as ctx:
            Client.connect("127.0.0.1:1", wait=0.5)
        self.assertIs(ctx.exception.code, grpc.StatusCode.UNAVAILABLE)
        self.assertIn("https://", str(ctx.exception))


if __name__ == "__main__":
    unittest.main()
