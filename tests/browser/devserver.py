#!/usr/bin/env python3
"""Development server for the dashboard (stdlib only).

Serves src/api/http/dashboard/index.html at `/`, the other files of that folder at
`/dashboard/<file>`, and proxies every other path (/v1/*, /healthz, /openapi.json, the
SSE stream /v1/events, ...) to a running landmark-registry:

    python3 tests/browser/devserver.py --upstream http://127.0.0.1:8080 [--listen 127.0.0.1:8000]

Files are read from disk on every request, so an edit shows on reload. With port 0
the bound address is printed as `devserver listening on ADDR`.
"""

import argparse
import http.client
import mimetypes
import pathlib
import socketserver
import sys
import urllib.parse
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

ROOT = pathlib.Path(__file__).resolve().parents[2] / "src" / "api" / "http" / "dashboard"
TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".svg": "image/svg+xml",
    ".json": "application/json",
}
HOP_BY_HOP = {
    "connection", "keep-alive", "proxy-authenticate", "proxy-authorization", "te",
    "trailers", "transfer-encoding", "upgrade", "host", "content-length",
}


class Handler(BaseHTTPRequestHandler):
    protocol_version = "HTTP/1.1"
    upstream = None  # urllib.parse.SplitResult
    quiet = False

    def log_message(self, fmt, *args):  # noqa: N802 (stdlib name)
        if not self.quiet:
            sys.stderr.write("devserver: " + (fmt % args) + "\n")

    # --- static files -------------------------------------------------------------
    def static_path(self):
        path = urllib.parse.urlsplit(self.path).path
        if path in ("/", "/index.html"):
            return ROOT / "index.html"
        if path.startswith("/dashboard/"):
            name = path[len("/dashboard/"):]
            if name and "/" not in name and not name.startswith("."):
                return ROOT / name
            return ROOT / "\0missing"
        return None

    def serve_static(self, file, head_only=False):
        if not file.is_file():
            body = b"not found\n"
            self.send_response(404)
            self.send_header("content-type", "text/plain")
            self.send_header("content-length", str(len(body)))
            self.end_headers()
            if not head_only:
                self.wfile.write(body)
            return
        body = file.read_bytes()
        ctype = TYPES.get(file.suffix) or mimetypes.guess_type(file.name)[0] or "application/octet-stream"
        self.send_response(200)
        self.send_header("content-type", ctype)
        self.send_header("content-length", str(len(body)))
        self.send_header("cache-control", "no-cache")
        self.end_headers()
        if not head_only:
            self.wfile.write(body)

    # --- proxy --------------------------------------------------------------------
    def proxy(self):
        length = int(self.headers.get("content-length") or 0)
        body = self.rfile.read(length) if length else None
        up = self.upstream
        conn = http.client.HTTPConnection(up.hostname, up.port or 80, timeout=3600)
        headers = {k: v for k, v in self.headers.items() if k.lower() not in HOP_BY_HOP}
        headers["host"] = up.netloc
        # The page is this server's, and the service only takes state-changing
        # requests from its own origin (or its configured CORS origins): a request
        # from the page here is the service's own page, one hop away.
        own = f"http://{self.headers.get('host', '')}"
        for k in [k for k in headers if k.lower() == "origin"]:
            if headers[k] == own:
                headers[k] = f"http://{up.netloc}"
        if body is not None:
            headers["content-length"] = str(len(body))
        try:
            conn.request(self.command, self.path, body=body, headers=headers)
            resp = conn.getresponse()
        except OSError as e:
            msg = f'{{"error": {{"code": "unavailable", "message": "devserver: upstream {up.netloc}: {e}", "details": {{}}}}}}'.encode()
            self.send_response(502)
            self.send_header("content-type", "application/json")
            self.send_header("content-length", str(len(msg)))
            self.end_headers()
            self.wfile.write(msg)
            return
        self.send_response(resp.status, resp.reason)
        for k, v in resp.getheaders():
            if k.lower() not in HOP_BY_HOP:
                self.send_header(k, v)
        known = resp.getheader("content-length")
        streaming = known is None
        if streaming:
            self.send_header("transfer-encoding", "chunked")
        else:
            self.send_header("content-length", known)
        self.end_headers()
        if self.command == "HEAD" or resp.status in (204, 304):
            if streaming:
                self.wfile.write(b"0\r\n\r\n")
            conn.close()
            return
        try:
            while True:
                chunk = resp.read1(65536) if streaming else resp.read(65536)
                if not chunk:
                    break
                if streaming:
                    self.wfile.write(b"%x\r\n%s\r\n" % (len(chunk), chunk))
                else:
                    self.wfile.write(chunk)
                self.wfile.flush()
            if streaming:
                self.wfile.write(b"0\r\n\r\n")
                self.wfile.flush()
        except (BrokenPipeError, ConnectionResetError):
            self.close_connection = True  # the browser went away (e.g. the SSE reader was aborted)
        finally:
            conn.close()

    def handle_any(self):
        file = self.static_path()
        if file is not None and self.command in ("GET", "HEAD"):
            self.serve_static(file, head_only=self.command == "HEAD")
        else:
            self.proxy()

    do_GET = do_HEAD = do_POST = do_PUT = do_PATCH = do_DELETE = do_OPTIONS = handle_any


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--upstream", required=True, help="the landmark-registry REST address, e.g. http://127.0.0.1:8080")
    ap.add_argument("--listen", default="127.0.0.1:8000", help="address to listen on (port 0: a free port)")
    ap.add_argument("--quiet", action="store_true", help="no request log")
    args = ap.parse_args()
    up = urllib.parse.urlsplit(args.upstream if "://" in args.upstream else "http://" + args.upstream)
    if up.scheme != "http":
        ap.error("--upstream must be http://HOST:PORT")
    Handler.upstream = up
    Handler.quiet = args.quiet
    host, _, port = args.listen.rpartition(":")
    socketserver.TCPServer.allow_reuse_address = True
    server = ThreadingHTTPServer((host or "127.0.0.1", int(port)), Handler)
    server.daemon_threads = True
    print(f"devserver listening on {server.server_address[0]}:{server.server_address[1]}", flush=True)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    main()
