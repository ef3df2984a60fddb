#!/usr/bin/env python3
"""An example robot loop: for each frame directory, ask the registry what it is
looking at, then report the view (mode "auto": fuse into the best match above the
server's threshold, else a new landmark).

Each frame's observation id is derived from its content, so a rerun of the loop,
or a retry after a dropped connection, adds nothing twice.

    landmark-registry demo --out demo-out --landmarks 3
    landmark-registry serve --db lab.db --config docker/landmark-registry.toml &
    python examples/robot_loop.py demo-out/frames/robot_b --server 127.0.0.1:50051

usage: robot_loop.py FRAMES [--server ADDR] [--api-key KEY] [--ca PEM]
                            [--client-cert PEM --client-key PEM] [-k K] [--mode MODE]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import grpc

from landmark_registry_client import Client, Frame, RegistryError


def frame_dirs(root: Path) -> list[Path]:
    """``root`` itself if it is a frame directory, else every frame directory below it."""
    if (root / "meta.json").exists():
        return [root]
    return sorted(p.parent for p in root.rglob("meta.json"))


def with_retries(call, attempts: int = 5):
    """Retry while the server is unreachable: safe, because the observation id makes
    the ingest idempotent (a retry returns the first result)."""
    for n in range(attempts):
        try:
            return call()
        except RegistryError as e:
            if e.code is not grpc.StatusCode.UNAVAILABLE or n == attempts - 1:
                raise
            time.sleep(0.5 * 2 ** n)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("frames", type=Path, help="a frame directory, or a folder of them")
    ap.add_argument("--server", default=None, help="host:port, http:// or https:// "
                    "(default $LANDMARK_SERVER or http://127.0.0.1:50051)")
    ap.add_argument("--api-key", default=None, help="default $LANDMARK_API_KEY")
    ap.add_argument("--ca", help="CA certificate (PEM) of a TLS server")
    ap.add_argument("--client-cert", help="client certificate (PEM), for mTLS")
    ap.add_argument("--client-key", help="client key (PEM), for mTLS")
    ap.add_argument("--server-name", help="name on the server certificate, if not the host's")
    ap.add_argument("-k", type=int, default=3, help="matches to ask for (default 3)")
    ap.add_argument("--mode", default="auto", choices=["auto", "create", "fuse"])
    args = ap.parse_args(argv)

    dirs = frame_dirs(args.frames)
    if not dirs:
        print(f"{args.frames}: no frame directories (with meta.json)", file=sys.stderr)
        return 2
    with Client.connect(args.server, args.api_key, ca=args.ca, client_cert=args.client_cert,
                        client_key=args.client_key, server_name=args.server_name,
                        wait=10) as client:
        print(f"{'frame':<28} {'top match':<28} {'sim':>6} {'yaw':>7}   ingested")
        failed = 0
        for d in dirs:
            frame = Frame.from_dir(d)
            try:
                matches = with_retries(lambda: client.query(frame, k=args.k))
                top = matches[0] if matches else None
                result = with_retries(lambda: client.ingest_frame(
                    frame, mode=args.mode, observation_id=frame.content_id()))
            except RegistryError as e:
                failed += 1
                where = f" ({e.field})" if e.field else ""
                print(f"{d.name:<28} error {e.code.name}{where}: {e.message}")
                continue
            seen = (f"{top.label or top.landmark_id[-8:]:<28} {top.similarity:6.3f} "
                    f"{top.yaw_deg if top.yaw_deg is not None else float('nan'):7.1f}"
                    if top else f"{'(nothing yet)':<28} {'':>6} {'':>7}")
            how = "new landmark" if result.created else "fused into"
            if result.similarity is not None:
                how += f" (sim {result.similarity:.3f})"
            # ids are UUIDv7: the head is a timestamp, the tail tells them apart
            print(f"{d.name:<28} {seen}   {how} …{result.landmark_id[-8:]} "
                  f"at yaw {result.view_yaw_deg:.1f} ({result.yaw_source})")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
