"""Interoperability from outside Rust: the Python client package
(clients/python, installed into a fresh venv by run.sh) against a running
landmark-registry, end to end.

usage: client.py plain ADDR DEMO_FRAMES    # no keys: loopback is admin
       client.py keys ADDR ROBOT_KEY VIEWER_KEY   # keys created before `serve`; robot key for rover-1
       client.py tls ADDR CERTS_DIR         # --tls-cert/--tls-key/--tls-client-ca from `certs`
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import time
import warnings
from pathlib import Path

import grpc
import numpy as np

from landmark_registry_client import (Camera, Client, FieldWarning, Frame, IngestResult,
                                      RegistryError, decode_png, spatiogram_pb2 as spb)

CHECKS: list[str] = []


def check(condition: bool, what: str, detail: object = "") -> None:
    if not condition:
        raise AssertionError(f"{what}: {detail}")
    CHECKS.append(what)


def raises(code: grpc.StatusCode, fn, *args, **kwargs) -> RegistryError:
    try:
        fn(*args, **kwargs)
    except RegistryError as e:
        check(e.code is code, f"{getattr(fn, '__name__', fn)} refused with {code.name}", repr(e))
        return e
    raise AssertionError(f"{getattr(fn, '__name__', fn)}: expected {code.name}, it succeeded")


def yaw_error(a: float, b: float) -> float:
    d = abs(a - b) % 360.0
    return min(d, 360.0 - d)


def spatiogram(object_id: int, seen_from_deg: float = 0.0) -> spb.Spatiogram:
    """A small hand-built spatiogram: three channels, three bins, one Gaussian each,
    laid out differently per object, as seen from azimuth seen_from_deg: view-frame
    points are the object's rotated by -azimuth (SPEC §2: p_L = R_y(azimuth) p_V)."""
    c, s = math.cos(math.radians(-seen_from_deg)), math.sin(math.radians(-seen_from_deg))
    channels = []
    for ch, name in enumerate(["r", "g", "Y"]):
        bins = []
        for k in range(3):
            x, y, z = 0.3 * (k - 1) + 0.1 * object_id, 0.2 + 0.3 * k, 0.1 * ((k + object_id) % 3)
            xr, zr = c * x + s * z, -s * x + c * z
            v = (0.05 + 0.02 * k) ** 2
            bins.append(spb.Bin(index=(5 * ch + 3 * k + object_id) % 32, n=1.0 / 3.0, components=[
                spb.Component(weight=1.0, mean=[xr, y, zr], cov=[v, 0.0, 0.0, v, 0.0, v])]))
        channels.append(spb.Channel(name=name, bins=bins))
    return spb.Spatiogram(scheme="rgY32", points=1000, channels=channels)


def drain(watch, want: int, timeout: float = 20.0) -> list:
    events, deadline = [], time.monotonic() + timeout
    while len(events) < want and time.monotonic() < deadline:
        e = watch.get(timeout=max(0.0, deadline - time.monotonic()))
        if e is None:
            break
        events.append(e)
    return events


def frame_from_arrays(d: Path) -> Frame:
    """The frame directory's images decoded to numpy arrays, then built back with
    Frame.from_arrays (so the package's PNG encoder is what the server reads)."""
    like = Frame.from_dir(d)
    left = decode_png((d / "left.png").read_bytes()).to_array()
    kw = {}
    if (d / "disparity.png").exists():
        raw = decode_png((d / "disparity.png").read_bytes()).to_array()
        kw["disparity"] = np.where(raw == 0, np.nan, raw / 256.0).astype(np.float32)
    else:
        kw["right"] = decode_png((d / "right.png").read_bytes()).to_array()
    c = like.camera
    return Frame.from_arrays(left, camera=Camera(c.fx, c.fy, c.cx, c.cy, c.baseline_m, c.doffs),
                             window=(like.window.x, like.window.y, like.window.w, like.window.h),
                             pitch_deg=like.pitch_deg, roll_deg=like.roll_deg, params=like.params,
                             **kw)


def plain(addr: str, demo: Path) -> None:
    client = Client.connect(addr, api_key="", wait=30)
    check(client.health() == "SERVING", "health SERVING")
    watch = client.watch()
    written: list[tuple[str, str]] = []  # (kind, landmark_id) in order

    # prebuilt spatiograms: create, idempotent retry, add an aspect with a given yaw
    ids = []
    for obj in range(4):
        args = dict(label=f"python-{obj}", robot_id="py-robot", sensor_id="py-cam",
                    captured_at="2026-12-13T12:00:00Z", observation_id=f"py-{obj}")
        made = client.create_landmark(spatiogram(obj), **args)
        again = client.create_landmark(spatiogram(obj), **args)
        check((again.landmark_id, again.aspect_id) == (made.landmark_id, made.aspect_id),
              "create retry with the same observation_id answers the first result", (made, again))
        ids.append(made.landmark_id)
        written.append(("created", made.landmark_id))
    added = client.add_aspect(ids[2], spatiogram(2, seen_from_deg=90.0), robot_id="py-robot",
                              sensor_id="py-cam", view_yaw_deg=90.0)
    check(added.yaw_source == "given" and added.view_yaw_deg == 90.0, "add_aspect given yaw", added)
    written.append(("fused", ids[2]))

    # query with yaw
    matches = client.query(spatiogram(2, seen_from_deg=40.0), k=3)
    top = matches[0]
    check(top.landmark_id == ids[2] and top.label == "python-2", "query top-1", matches)
    check(top.yaw_deg is not None and yaw_error(top.yaw_deg, 40.0) < 5.0, "query yaw within 5 deg",
          top.yaw_deg)
    check(top.yaw_confidence is not None, "query yaw confidence", top)
    floor = client.query(spatiogram(2, seen_from_deg=40.0), k=3, min_similarity=top.similarity)
    check([m.landmark_id for m in floor] == [ids[2]], "min_similarity keeps only the top", floor)
    got = client.get_landmark(ids[2])
    check(got.aspects == 2 and got.spatiogram.scheme == "rgY32", "get_landmark", got)
    aspects = list(client.list_aspects(ids[2]))
    check([a.observation_id for a in aspects][:1] == ["py-2"] and aspects[0].robot_id == "py-robot",
          "list_aspects with provenance", aspects)
    # a is the query, b the reference: the yaw is a's view of b
    cmp = client.compare(spatiogram(2, seen_from_deg=40.0), ids[2])
    check(yaw_error(cmp.yaw_deg, 40.0) < 5.0 and cmp.curve, "compare spatiogram vs landmark", cmp)
    back = client.compare(got, spatiogram(2, seen_from_deg=40.0), estimate_yaw=True)
    check(yaw_error(back.yaw_deg, -40.0) < 5.0, "compare the other way round: minus the yaw", back)

    # errors: one exception type with the gRPC code and the field
    raises(grpc.StatusCode.NOT_FOUND, client.get_landmark, "00000000-0000-7000-8000-000000000000")
    bad = spatiogram(0)
    del bad.channels[0].bins[0].components[0].cov[:]
    e = raises(grpc.StatusCode.INVALID_ARGUMENT, client.create_landmark, bad, robot_id="py",
               sensor_id="cam")
    check(e.field == "spatiogram.channels[0].bins[0].components[0].cov", "BadRequest field", e)

    # a real frame directory (robot A: disparity), ingested with an observation id
    name = next(p.name[:-len("_az000")] for p in sorted((demo / "robot_a").glob("*_az000"))
                if (demo / "robot_b" / p.name.replace("_az000", "_az045")).is_dir())
    view0 = demo / "robot_a" / f"{name}_az000"
    frame = Frame.from_dir(view0)
    first = client.ingest_frame(frame, mode="create", observation_id=frame.content_id())
    check(first.created and first.yaw_source == "given" and first.points > 100, "ingest a frame dir",
          first)
    written.append(("created", first.landmark_id))
    retry = client.ingest_frame(frame, mode="create", observation_id=frame.content_id())
    check((retry.landmark_id, retry.aspect_id) == (first.landmark_id, first.aspect_id),
          "ingest retry with the same observation_id gives the same aspect", (first, retry))
    other = Frame.from_dir(demo / "robot_a" / f"{name}_az090")
    e = raises(grpc.StatusCode.ALREADY_EXISTS, client.ingest_frame, other, mode="fuse",
               landmark_id=first.landmark_id, observation_id=frame.content_id())
    check(e.field == "observation_id", "reused observation_id names the field", e)
    e = raises(grpc.StatusCode.INVALID_ARGUMENT, client.ingest_frame, frame, mode="sideways")
    check(e.field == "mode", "bad mode names the field", e)
    fused = client.ingest_frame(other, mode="fuse", landmark_id=first.landmark_id,
                                observation_id=other.content_id())
    check(not fused.created and fused.landmark_id == first.landmark_id, "fuse a second view", fused)
    written.append(("fused", first.landmark_id))

    # the same frames from numpy arrays: the server computes the same spatiogram
    for d in (view0, demo / "robot_b" / f"{name}_az045"):
        from_arrays = client.build_spatiogram(frame_from_arrays(d)).spatiogram
        built = client.build_spatiogram(Frame.from_dir(d))
        from_files = built.spatiogram
        check(built.warnings == tuple(FieldWarning(w.field, w.message) for w in built.raw.warnings),
              "build warnings are the response's", built.warnings)
        check(from_arrays == from_files and from_files.points > 100,
              f"Frame.from_arrays == Frame.from_dir ({d.parent.name}/{d.name}, "
              f"{Frame.from_dir(d).depth_source})", (from_arrays.points, from_files.points))

    # a raw stereo pair from the other robot, 45 deg between the enrolled views
    pair = Frame.from_dir(demo / "robot_b" / f"{name}_az045")
    seen = client.query(pair, k=2)
    check(seen and seen[0].landmark_id == first.landmark_id, f"raw stereo query finds the {name}",
          seen)
    check(seen.measure == seen.raw.measure and seen.warnings == (), "query answer: measure, no warnings",
          (seen.measure, seen.warnings))
    check(yaw_error(seen[0].yaw_deg, 45.0) < 20.0, "raw stereo query yaw near 45 deg", seen[0])

    # a stream of frames: one result per frame, errors in place
    results = client.ingest_frames([(pair, dict(mode="fuse", landmark_id=first.landmark_id,
                                                observation_id=pair.content_id())),
                                    (frame, dict(mode="sideways"))])
    check(isinstance(results[0], IngestResult) and isinstance(results[1], RegistryError)
          and results[1].code is grpc.StatusCode.INVALID_ARGUMENT, "ingest_frames", results)
    written.append(("fused", first.landmark_id))

    listed = [s.landmark_id for s in client.list_landmarks(page_size=2)]
    check(sorted(listed) == sorted(ids + [first.landmark_id]), "list_landmarks over cursors", listed)
    client.delete_landmark(ids[0])
    written.append(("deleted", ids[0]))

    events = drain(watch, len(written))
    check([(e.kind, e.landmark_id) for e in events] == written, "watch saw every write in order",
          [(e.kind, e.landmark_id) for e in events])
    check(all(b.sequence > a.sequence for a, b in zip(events, events[1:])), "sequences increase")
    watch.close()

    # resume after a position: replayed when the proto has `after`, else from now
    mid = events[len(events) // 2].sequence
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        resumed = client.watch(after=mid)
    if resumed.replaying:
        again = drain(resumed, len(events) - len(events) // 2 - 1, timeout=10)
        check([e.sequence for e in again] == [e.sequence for e in events if e.sequence > mid],
              "watch(after=...) replays what came after", again)
    client.create_landmark(spatiogram(9), label="late", robot_id="py-robot", sensor_id="py-cam")
    late = drain(resumed, 1, timeout=10)
    check(late and late[0].kind == "created" and late[0].sequence > mid,
          f"watch(after=...) {'replays and ' if resumed.replaying else 'falls back to now, '}"
          "sees new writes", late)
    resumed.close()

    # one frame through the CLI, then through this client with its derived id: the
    # same observation, answered without adding anything (docs/API.md, Idempotency)
    binary = os.environ.get("INTEROP_BIN")
    if binary:
        shared = demo / "robot_a" / f"{name}_az180"
        subprocess.run([binary, "ingest", "--server", addr, str(shared)], check=True,
                       capture_output=True, timeout=120)
        def total() -> int:
            return sum(s.aspects for s in client.list_landmarks())
        before = total()
        again = Frame.from_dir(shared)
        r = client.ingest_frame(again, observation_id=again.content_id(again.meta.get("robot_id", "")))
        check(r.replayed, "the CLI's frame sent again from Python is the same observation", r)
        check(total() == before, "nothing added", (before, total()))
    client.close()


def keys(addr: str, robot_key: str, viewer_key: str) -> None:
    anonymous = Client.connect(addr, api_key="", wait=30)
    check(anonymous.health() == "SERVING", "health stays open without a key")
    raises(grpc.StatusCode.UNAUTHENTICATED, anonymous.query, spatiogram(1), k=1)
    raises(grpc.StatusCode.UNAUTHENTICATED, Client.connect(addr, api_key="lmk_nope").query,
           spatiogram(1), k=1)
    robot = Client.connect(addr, api_key=robot_key)
    viewer = Client.connect(addr, api_key=viewer_key)
    watch = viewer.watch()
    made = robot.create_landmark(spatiogram(1), label="keyed", sensor_id="rover-1-cam",
                                 observation_id="keyed-1")
    aspect = next(robot.list_aspects(made.landmark_id))
    check(aspect.robot_id == "rover-1", "an omitted robot_id is taken from the robot key", aspect)
    raises(grpc.StatusCode.PERMISSION_DENIED, robot.create_landmark, spatiogram(2),
           robot_id="rover-2", sensor_id="cam")
    raises(grpc.StatusCode.PERMISSION_DENIED, viewer.create_landmark, spatiogram(2),
           robot_id="rover-1", sensor_id="cam")
    matches = viewer.query(spatiogram(1), k=1)
    check(matches and matches[0].landmark_id == made.landmark_id, "viewer key queries", matches)
    got = drain(watch, 1)
    check(got and got[0].landmark_id == made.landmark_id, "viewer key watches", got)
    watch.close()
    for c in (anonymous, robot, viewer):
        c.close()


def tls(addr: str, certs: Path) -> None:
    ca, cert, key = certs / "ca.pem", certs / "rover-1.pem", certs / "rover-1.key"
    # the server certificate is for "localhost"; the server listens on 127.0.0.1
    with Client.connect(addr, ca=ca, client_cert=cert, client_key=key, server_name="localhost",
                        wait=30) as c:
        check(c.health() == "SERVING", "mTLS health")
        made = c.create_landmark(spatiogram(3), label="over tls", robot_id="rover-1",
                                 sensor_id="cam")
        check(c.query(spatiogram(3), k=1)[0].landmark_id == made.landmark_id, "mTLS query")
    with Client.connect(f"https://{addr}", ca=ca.read_bytes(), server_name="localhost") as c:
        raises(grpc.StatusCode.UNAVAILABLE, c.health)  # no client certificate: refused
    with Client.connect(addr, api_key="") as c:
        raises(grpc.StatusCode.UNAVAILABLE, c.health)  # plaintext to a TLS port


def main() -> None:
    mode, addr, *rest = sys.argv[1:]
    started = time.monotonic()
    {"plain": lambda: plain(addr, Path(rest[0])),
     "keys": lambda: keys(addr, rest[0], rest[1]),
     "tls": lambda: tls(addr, Path(rest[0]))}[mode]()
    print(f"python interop {mode} ok: {len(CHECKS)} checks in {time.monotonic() - started:.1f} s")


if __name__ == "__main__":
    main()
