#!/usr/bin/env python3
"""Local HTTPS test server for app/http_download_test.cc (`spade models download` against real TLS, offline).

Usage: https_server.py --cert CERT --key KEY --file FILE --port-file PATH [--lifetime S]
Listens on 127.0.0.1 on a free port, writes the port to --port-file once it listens, and serves:
  /file                 FILE, with Range support (206 + Content-Range; 416 past the end)
  /redirect/N           a redirect chain of N hops (302 absolute, 301/307 relative) ending at /file
  /cut                  FILE, but a request without Range gets half of it, then the connection is closed
  /truncated            the first half of FILE as a complete response (a file that fails verification)
  /garbage              a few bytes that are no checkpoint
  /drive/uc?id=ID       a Google-Drive-style confirmation page (HTML form with a confirm token) for ID;
  /drive/download?...   FILE when id, confirm and uuid match the page's form, else 403
  anything else         404 Not Found
Exits after --lifetime seconds (default 600), so that a crashed test leaves nothing running.
"""
import argparse
import http.server
import os
import re
import socket
import ssl
import sys
import threading
import urllib.parse

TOKEN_UUID = "3f6c2a8e-5d1b-4c7a-9e0f-1a2b3c4d5e6f"


class Handler(http.server.BaseHTTPRequestHandler):
    protocol_version = "HTTP/1.0"
    server_version = "spade-test-https/1"

    def log_message(self, fmt, *args):  # quiet: the test prints curl's side
        sys.stderr.write("server: " + (fmt % args) + "\n")

    def send_bytes(self, data, content_type="application/octet-stream", status=200, extra=None):
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(data)))
        for k, v in (extra or {}).items():
            self.send_header(k, v)
        self.end_headers()
        self.wfile.write(data)

    def serve_file(self, cut=False):
        size = os.path.getsize(self.server.file)
        start = 0
        rng = self.headers.get("Range")
        if rng:
            m = re.fullmatch(r"bytes=(\d+)-", rng.strip())
            if not m:
                return self.send_bytes(b"bad range", "text/plain", 400)
            start = int(m.group(1))
            if start >= size:
                return self.send_bytes(b"", "text/plain", 416, {"Content-Range": "bytes */%d" % size})
            self.send_response(206)
            self.send_header("Content-Range", "bytes %d-%d/%d" % (start, size - 1, size))
        else:
            self.send_response(200)
        self.send_header("Content-Type", "application/octet-stream")
        self.send_header("Content-Length", str(size - start))
        self.send_header("Accept-Ranges", "bytes")
        self.end_headers()
        stop = size // 2 if (cut and not rng) else size
        with open(self.server.file, "rb") as f:
            f.seek(start)
            pos = start
            while pos < stop:
                chunk = f.read(min(1 << 20, stop - pos))
                if not chunk:
                    break
                self.wfile.write(chunk)
                pos += len(chunk)
        if stop < size:  # the cut: close the TCP connection without a TLS close_notify
            self.wfile.flush()
            self.close_connection = True
            raw = socket.socket(fileno=os.dup(self.connection.fileno()))
            raw.shutdown(socket.SHUT_RDWR)
            raw.close()

    def do_GET(self):
        url = urllib.parse.urlsplit(self.path)
        query = urllib.parse.parse_qs(url.query)
        base = "https://127.0.0.1:%d" % self.server.server_address[1]
        if url.path == "/file":
            return self.serve_file()
        if url.path == "/cut":
            return self.serve_file(cut=True)
        m = re.fullmatch(r"/redirect/(\d+)", url.path)
        if m:
            n = int(m.group(1))
            if n == 0:
                target, status = base + "/file", 302
            elif n % 2:
                target, status = "/redirect/%d" % (n - 1), 301
            else:
                target, status = base + "/redirect/%d" % (n - 1), 307
            self.send_response(status)
            self.send_header("Location", target)
            self.send_header("Content-Length", "0")
            return self.end_headers()
        if url.path == "/truncated":
            with open(self.server.file, "rb") as f:
                data = f.read()
            return self.send_bytes(data[: len(data) // 2])
        if url.path == "/garbage":
            return self.send_bytes(b"this is not a checkpoint\n" * 40)
        if url.path == "/drive/uc":
            file_id = query.get("id", [""])[0]
            page = (
                "<!DOCTYPE html><html><head><title>Google Drive - Virus scan warning</title></head><body>"
                "<p>Google Drive can't scan this file for viruses.</p>"
                '<form id="download-form" action="%s/drive/download" method="get">'
                '<input type="submit" id="uc-download-link" value="Download anyway"/>'
                '<input type="hidden" name="id" value="%s">'
                '<input type="hidden" name="export" value="download">'
                '<input type="hidden" name="confirm" value="t">'
                '<input type="hidden" name="uuid" value="%s"></form></body></html>' % (base, file_id, TOKEN_UUID)
            )
            return self.send_bytes(page.encode(), "text/html; charset=utf-8", 200,
                                   {"Set-Cookie": "download_warning=1; Path=/"})
        if url.path == "/drive/download":
            ok = query.get("confirm") == ["t"] and query.get("uuid") == [TOKEN_UUID] and query.get("id", [""])[0]
            if not ok:
                return self.send_bytes(b"<html>missing confirm token</html>", "text/html", 403)
            return self.serve_file()
        return self.send_bytes(b"<html><body>404 Not Found</body></html>", "text/html", 404)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--cert", required=True)
    ap.add_argument("--key", required=True)
    ap.add_argument("--file", required=True)
    ap.add_argument("--port-file", required=True)
    ap.add_argument("--lifetime", type=float, default=600)
    a = ap.parse_args()
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    server.daemon_threads = True
    server.file = a.file
    ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
    ctx.load_cert_chain(a.cert, a.key)
    server.socket = ctx.wrap_socket(server.socket, server_side=True)
    timer = threading.Timer(a.lifetime, lambda: os._exit(0))
    timer.daemon = True
    timer.start()
    tmp = a.port_file + ".tmp"
    with open(tmp, "w") as f:
        f.write(str(server.server_address[1]))
    os.replace(tmp, a.port_file)  # atomic: the test never reads a half-written port
    server.serve_forever()


if __name__ == "__main__":
    main()
