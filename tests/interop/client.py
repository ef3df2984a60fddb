"""A Python grpcio client, generated from proto/ at run time, ingesting and querying
against a running landmark-registry (interoperability outside Rust).

usage: client.py GRPC_ADDR GENERATED_DIR
"""

import math
import sys

import grpc


def gaussian_blob(cx, cy, cz, sigma):
    v = sigma * sigma
    return {"weight": 1.0, "mean": [cx, cy, cz], "cov": [v, 0.0, 0.0, v, 0.0, v]}


def spatiogram(pb, object_id, seen_from_deg=0.0):
    """A small hand-built spatiogram: three channels, a few bins, one Gaussian each,
    laid out differently per object, as seen from azimuth seen_from_deg: view-frame
    points are the object's rotated by -azimuth (SPEC §2: p_L = R_y(azimuth) p_V)."""
    c, s = math.cos(math.radians(-seen_from_deg)), math.sin(math.radians(-seen_from_deg))
    channels = []
    for ch, name in enumerate(["r", "g", "Y"]):
        bins = []
        for k in range(3):
            x, y, z = 0.3 * (k - 1) + 0.1 * object_id, 0.2 + 0.3 * k, 0.1 * ((k + object_id) % 3)
            xr, zr = c * x + s * z, -s * x + c * z
            blob = gaussian_blob(xr, y, zr, 0.05 + 0.02 * k)
            bins.append(pb.Bin(index=(5 * ch + 3 * k + object_id) % 32, n=1.0 / 3.0,
                               components=[pb.Component(**blob)]))
        channels.append(pb.Channel(name=name, bins=bins))
    return pb.Spatiogram(scheme="rgY32", points=1000, channels=channels)


def main():
    addr, generated = sys.argv[1], sys.argv[2]
    sys.path.insert(0, generated)
    from landmark.v1 import registry_pb2 as rpb  # noqa: E402
    from landmark.v1 import registry_pb2_grpc as rgrpc  # noqa: E402
    from landmark.v1 import spatiogram_pb2 as spb  # noqa: E402

    channel = grpc.insecure_channel(addr)
    grpc.channel_ready_future(channel).result(timeout=30)
    stub = rgrpc.LandmarkRegistryStub(channel)

    ids = []
    for obj in range(4):
        made = stub.CreateLandmark(rpb.CreateLandmarkRequest(
            label=f"python-{obj}", spatiogram=spatiogram(spb, obj), robot_id="py-robot",
            sensor_id="py-cam", captured_at="2026-12-13T12:00:00Z", observation_id=f"py-{obj}"))
        ids.append(made.landmark_id)
        # a retry with the same observation id answers with the same landmark
        again = stub.CreateLandmark(rpb.CreateLandmarkRequest(
            label=f"python-{obj}", spatiogram=spatiogram(spb, obj), robot_id="py-robot",
            sensor_id="py-cam", captured_at="2026-12-13T12:00:00Z", observation_id=f"py-{obj}"))
        assert again.landmark_id == made.landmark_id, (again, made)

    added = stub.AddAspect(rpb.AddAspectRequest(
        landmark_id=ids[2], spatiogram=spatiogram(spb, 2, seen_from_deg=90.0), robot_id="py-robot",
        sensor_id="py-cam", view_yaw_deg=90.0))
    assert added.yaw_source == "given", added

    result = stub.Query(rpb.QueryRequest(spatiogram=spatiogram(spb, 2, seen_from_deg=40.0), k=3))
    assert result.matches[0].landmark_id == ids[2], result
    yaw = result.matches[0].yaw_deg
    err = min(abs(yaw - 40.0), 360.0 - abs(yaw - 40.0))
    assert err < 5.0, f"estimated yaw {yaw}"

    got = stub.GetLandmark(rpb.GetLandmarkRequest(landmark_id=ids[2]))
    assert got.aspects == 2 and got.spatiogram.scheme == "rgY32", got

    try:
        stub.GetLandmark(rpb.GetLandmarkRequest(landmark_id="00000000-0000-7000-8000-000000000000"))
        raise AssertionError("expected NOT_FOUND")
    except grpc.RpcError as e:
        assert e.code() == grpc.StatusCode.NOT_FOUND, e
    bad = spatiogram(spb, 0)
    del bad.channels[0].bins[0].components[0].cov[:]
    try:
        stub.CreateLandmark(rpb.CreateLandmarkRequest(spatiogram=bad, robot_id="py", sensor_id="cam"))
        raise AssertionError("expected INVALID_ARGUMENT")
    except grpc.RpcError as e:
        assert e.code() == grpc.StatusCode.INVALID_ARGUMENT, e
        assert "cov" in e.details(), e.details()

    listing = stub.ListLandmarks(rpb.ListLandmarksRequest(limit=10))
    assert len(listing.landmarks) == 4, listing
    print(f"python interop ok: {len(ids)} landmarks, top match {result.matches[0].label} "
          f"similarity {result.matches[0].similarity:.3f} yaw {yaw:.1f} deg")


if __name__ == "__main__":
    main()
