"""The review server (`review --serve`) under hostile requests: every one is answered 4xx in one
JSON line (or dropped after the timeout), nothing outside the page folder is served, nothing
prints a traceback, and the server keeps answering; with a small fuzz of malformed requests."""

from __future__ import annotations

import contextlib
import json
import os
import socket
import threading
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sakuga_render import api
from sakuga_render.cli import main
from sakuga_render.review import server as server_module
from sakuga_render.review.page import LiveSession, endpoints, write_page

from rigkit import mini_character

TIMEOUT = 0.5  # the server's socket timeout in these tests (REQUEST_TIMEOUT is 10 s)


def _page(root: Path):
    """The mini character's page in ``root/page``: (shot path, shot, rig, folder)."""
    _, _, shot_path = mini_character(root / "rig", n_frames=12)
    shot = api.open_shot(shot_path)
    rig = shot.renderable_rig()
    folder = root / "page"
    write_page(folder, shot.name, rig, shot.plan, api.smooth_plan(shot), scale=0.5)
    return shot_path, shot, rig, folder


@contextlib.contextmanager
def serving(session: LiveSession, folder: Path):
    """``session`` served on a free port in a thread (socket timeout `TIMEOUT`): the port."""
    mp = pytest.MonkeyPatch()
    mp.setattr(server_module, "REQUEST_TIMEOUT", TIMEOUT)
    srv = server_module.make_server(folder, endpoints(session), 0, hosts=("studio-pc",),
                                    quiet=True)
    mp.undo()
    thread = threading.Thread(target=srv.serve_forever, daemon=True)
    thread.start()
    try:
        yield srv.server_address[1]
    finally:
        srv.shutdown()
        srv.server_close()
        thread.join(timeout=10)


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    """A served page of the mini character, with a secret beside the page folder and symlinks
    inside it that lead to the secret (a file and a folder) and to a file of the page."""
    root = tmp_path_factory.mktemp("served")
    _, shot, rig, folder = _page(root)
    secret = root / "secret"
    secret.mkdir()
    (secret / "key.txt").write_text("top secret")
    os.symlink(secret / "key.txt", folder / "leak.txt")
    os.symlink(secret, folder / "leakdir")
    os.symlink(folder / "data.json", folder / "same.json")
    session = LiveSession(folder, shot.name, rig, shot.motion, shot.settings, scale=0.5)
    with serving(session, folder) as port:
        yield port, folder


def raw(port: int, data: bytes, *, wait: float = 5.0) -> tuple[int | None, bytes]:
    """Send ``data`` as is and read the answer until the server closes: (status, body);
    status None: closed without an answer, 0: an HTTP/0.9 answer."""
    with socket.create_connection(("127.0.0.1", port), timeout=wait) as s:
        try:
            s.sendall(data)
        except (BrokenPipeError, ConnectionResetError):
            pass
        chunks = []
        try:
            while chunk := s.recv(65536):
                chunks.append(chunk)
        except ConnectionResetError:
            pass
    answer = b"".join(chunks)
    if not answer:
        return None, b""
    if not answer.startswith(b"HTTP/"):
        return 0, answer  # an HTTP/0.9 answer (a request line of two words): no status line
    head, _, body = answer.partition(b"\r\n\r\n")
    return int(head.split(b" ", 2)[1]), body


def request(port: int, method: str, path: str, body: bytes | None = None, *,
            headers: dict[str, str] | None = None) -> tuple[int | None, bytes]:
    h = {"Host": f"127.0.0.1:{port}", "Connection": "close"}  # `raw` reads until the close
    if body is not None:
        h |= {"Content-Type": "application/json", "Content-Length": str(len(body))}
    h |= headers or {}
    lines = [f"{method} {path} HTTP/1.1"] + [f"{k}: {v}" for k, v in h.items() if v is not None]
    return raw(port, ("\r\n".join(lines) + "\r\n\r\n").encode("latin-1") + (body or b""))


def error_of(answer: tuple[int | None, bytes]) -> str:
    return json.loads(answer[1])["error"]


def test_page_files_are_served_and_nothing_outside_the_folder(live, capfd):
    port, folder = live
    status, body = request(port, "GET", "/")
    assert status == 200 and body == (folder / "index.html").read_bytes()
    status, body = request(port, "GET", "/data.js?v=3")
    assert status == 200 and body == (folder / "data.js").read_bytes()
    img = next((folder / "img").iterdir())
    assert request(port, "GET", f"/img/{img.name}") == (200, img.read_bytes())
    # a symlink that stays inside the folder is followed
    assert request(port, "GET", "/same.json")[0] == 200
    for path in ("/leak.txt", "/leakdir/key.txt", "/leakdir/", "/leakdir", "/img/", "/img",
                 "/../secret/key.txt", "/%2e%2e/secret/key.txt", "/img/..%2f..%2fsecret%2fkey.txt",
                 "/nothing.png"):
        status, body = request(port, "GET", path)
        assert status == 404 and b"top secret" not in body, (path, status, body)
    assert request(port, "HEAD", "/leak.txt")[0] == 404
    for path in ("/index.html%00.png", "/%ff%fe", "/img%5c..%5cdata.js"):
        assert request(port, "GET", path)[0] == 400, path
    status, _ = raw(port, f"GET /index\x00.html HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n"
                    .encode("latin-1"))
    assert status == 400
    assert "Traceback" not in capfd.readouterr().err


@pytest.mark.parametrize("body,status,message", [
    (b"\xff\xfe{}", 400, "not UTF-8 (byte 0)"),
    (b"[" * 100000 + b"]" * 100000, 400, "nested too deeply"),
    (b'{"a":' * 40 + b"1" + b"}" * 40, 400, "nested more than 32 deep"),
    (b'{"koma": NaN}', 400, "holds NaN, which is not JSON"),
    (b'{"koma": 2, "koma": 3}', 400, "the key 'koma' appears twice"),
    (b'{"koma": ', 400, "invalid JSON at line 1"),
    (b'[1, 2]', 400, "expected a JSON object"),
    (b'{"spacing": ["even"]}', 400, "spacing [\"even\"]: choose from even, tame"),
    (b'{"koma": 2.5}', 400, "koma 2.5: koma is the frames each drawing is held, an integer >= 1"),
    (b'{"koma": "2.5"}', 400, "koma '2.5': expected an integer"),
    (b'{"koma": true}', 400, "koma true: expected an integer"),
    (b'{"koma": {"x": 1}}', 400, "koma {\"x\": 1}: expected an integer"),
    (b'{"seed": 1e30}', 400, "seed 1e+30: expected a whole number"),
    (b'{"seed": 99999999999999999999}', 400, "seed 99999999999999999999: expected an integer of "
                                             "at most 9007199254740992"),
    (b'{"tame": "1e999"}', 400, "tame inf: a tame strength must be > 1"),
    (b'{"tame": [3]}', 400, "tame [3]: expected a number"),
    (b'{"fps": 30}', 400, "unknown setting 'fps'"),
])
def test_bad_bodies_are_answered_400_in_one_line(live, capfd, body, status, message):
    port, _ = live
    answer = request(port, "POST", "/api/plan", body)
    assert answer[0] == status
    assert message in error_of(answer) and "\n" not in error_of(answer)
    assert "Traceback" not in capfd.readouterr().err


@pytest.mark.parametrize("length,status,message", [
    ("abc", 400, "Content-Length 'abc' is not a byte count"),
    ("-5", 400, "Content-Length '-5' is not a byte count"),
    ("1e3", 400, "is not a byte count"),
    ("1000000000000", 413, "Content-Length 1000000000000 is over the limit of 1048576 bytes"),
    (None, 411, "no Content-Length"),
])
def test_bad_content_lengths_are_refused_without_reading(live, length, status, message):
    port, _ = live
    t0 = time.monotonic()
    answer = request(port, "POST", "/api/plan", b"{}", headers={"Content-Length": length})
    assert answer[0] == status and message in error_of(answer)
    assert time.monotonic() - t0 < TIMEOUT  # answered at once, not after waiting for a body


def test_a_body_that_never_arrives_times_out(live, capfd):
    port, _ = live
    t0 = time.monotonic()
    head = (f"POST /api/plan HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nContent-Type: application/json"
            "\r\nContent-Length: 100\r\n\r\n{\"koma\"")
    with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
        s.sendall(head.encode())  # and the socket stays open: the server must answer by itself
        answer = b""
        while chunk := s.recv(65536):
            answer += chunk
    assert answer.startswith(b"HTTP/1.1 408 ") and b"did not arrive within 0.5 s" in answer
    assert TIMEOUT <= time.monotonic() - t0 < TIMEOUT + 5
    # a client that connects and sends nothing is dropped, and others are answered meanwhile
    with socket.create_connection(("127.0.0.1", port), timeout=10) as idle:
        assert request(port, "GET", "/api/session")[0] == 200
        assert idle.recv(10) == b""
    assert "Traceback" not in capfd.readouterr().err


def _answers(f) -> list[tuple[int, bytes]]:
    """Read HTTP answers (each with a Content-Length) from the socket file ``f`` until EOF."""
    out = []
    while line := f.readline():
        head = [line]
        while (h := f.readline()) not in (b"\r\n", b""):
            head.append(h)
        length = next(int(h.split(b":")[1]) for h in head if h.lower().startswith(b"content-length"))
        out.append((int(line.split()[1]), f.read(length)))
    return out


def test_a_connection_is_kept_for_the_next_request(live):
    """HTTP/1.1 keep-alive: a re-plan goes out on the open connection, and a body the
    server does not read (a GET's) closes the connection rather than being read as a request."""
    port, folder = live
    host = f"Host: 127.0.0.1:{port}\r\n"
    plan = (f"POST /api/plan HTTP/1.1\r\n{host}Content-Type: application/json\r\n"
            "Content-Length: 13\r\n\r\n{\"koma\": \"2\"}").encode()
    with socket.create_connection(("127.0.0.1", port), timeout=10) as s, s.makefile("rb") as f:
        s.sendall(f"GET /api/session HTTP/1.1\r\n{host}\r\n".encode())
        s.sendall(plan)
        s.sendall(f"GET /data.js HTTP/1.1\r\n{host}Connection: close\r\n\r\n".encode())
        got = _answers(f)
    assert [g[0] for g in got] == [200, 200, 200]
    assert json.loads(got[1][1])["settings"]["koma"] == 2
    assert got[2][1] == (folder / "data.js").read_bytes()
    with socket.create_connection(("127.0.0.1", port), timeout=10) as s, s.makefile("rb") as f:
        s.sendall(f"GET /data.js HTTP/1.1\r\n{host}Content-Length: {len(plan)}\r\n\r\n"
                  .encode() + plan)
        got = _answers(f)  # the server closes after the GET: the POST in its body is not run
    assert [g[0] for g in got] == [200]


@pytest.mark.parametrize("host,status", [
    ("127.0.0.1:{port}", 200), ("localhost:{port}", 200), ("LOCALHOST:{port}", 200),
    ("[::1]:{port}", 200), ("studio-pc:{port}", 200),
    ("attacker.example:{port}", 403), ("attacker.example", 403), ("127.0.0.1", 403),
    ("127.0.0.1:1", 403), ("localhost.attacker.example:{port}", 403), ("", 403), (None, 403),
])
def test_only_this_servers_host_names_are_answered(live, host, status):
    """DNS rebinding: a page of attacker.example whose name now resolves to 127.0.0.1 sends
    Host: attacker.example; the page and the API refuse it."""
    port, _ = live
    value = None if host is None else host.format(port=port)
    for method, path in (("GET", "/"), ("GET", "/api/session")):
        answer = request(port, method, path, headers={"Host": value})
        assert answer[0] == status, (method, path, value)
    answer = request(port, "POST", "/api/plan", b'{"koma": 2}', headers={"Host": value})
    assert answer[0] == status
    if status == 403:
        assert "is not this server's" in error_of(answer)


@pytest.mark.parametrize("headers,status,message", [
    ({"Origin": "http://attacker.example"}, 403, "'http://attacker.example' (another site)"),
    ({"Origin": "null"}, 403, "another site"),
    ({"Origin": "http://127.0.0.1:1"}, 403, "another site"),
    ({"Sec-Fetch-Site": "cross-site"}, 403, "a cross-site request"),
    ({"Content-Type": "text/plain"}, 415, "Content-Type: application/json"),
    ({"Content-Type": "application/x-www-form-urlencoded"}, 415, "application/json"),
    ({"Content-Type": "application/json; charset=latin-1"}, 415, "application/json"),
    ({"Content-Type": None}, 415, "application/json"),
    ({"Transfer-Encoding": "chunked"}, 411, "chunked"),
])
def test_cross_site_calls_are_refused(live, headers, status, message):
    port, _ = live
    answer = request(port, "POST", "/api/plan", b'{"koma": 2}', headers=headers)
    assert answer[0] == status and message in error_of(answer), answer
    if "Origin" in headers:
        answer = request(port, "GET", "/api/session", headers=headers)
        assert answer[0] == 403


def test_same_origin_calls_are_answered(live):
    port, _ = live
    for origin in (f"http://127.0.0.1:{port}", f"http://localhost:{port}", None):
        answer = request(port, "POST", "/api/plan", b'{"koma": "2"}',
                         headers={"Origin": origin, "Sec-Fetch-Site": "same-origin",
                                  "Content-Type": "application/json; charset=UTF-8"})
        assert answer[0] == 200 and json.loads(answer[1])["settings"]["koma"] == 2
    assert request(port, "GET", "/api/plan")[0] == 405
    assert request(port, "POST", "/api/session", b"{}")[0] == 405
    assert request(port, "POST", "/api/nothing", b"{}")[0] == 404
    assert request(port, "POST", "/index.html", b"{}")[0] == 404
    assert request(port, "PUT", "/api/plan", b"{}")[0] == 501


GOOD = (b"POST /api/plan HTTP/1.1\r\nHost: 127.0.0.1:PORT\r\nContent-Type: application/json\r\n"
        b"Connection: close\r\nContent-Length: 13\r\n\r\n{\"koma\": \"2\"}")


@st.composite
def mangled(draw):
    data = bytearray(GOOD)
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(data)))
        action = draw(st.sampled_from(["flip", "cut", "insert", "truncate"]))
        if action == "flip" and i < len(data):
            data[i] = draw(st.integers(0, 255))
        elif action == "cut":
            del data[i:i + draw(st.integers(1, 20))]
        elif action == "insert":
            data[i:i] = draw(st.sampled_from([b"\x00", b"\r\n", b"%00", b"\xff", b"[" * 50, b"..",
                                              b"-", b"9" * 30, b"\r\n\r\n", b":", b" "]))
        else:
            del data[i:]
    return bytes(data)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=mangled())
def test_fuzzed_requests_get_an_answer_and_no_traceback(live, capfd, data):
    port, _ = live
    data = data.replace(b"PORT", str(port).encode())
    t0 = time.monotonic()
    status, _ = raw(port, data)
    assert status in (None, 0) or 400 <= status < 600 or status == 200
    assert time.monotonic() - t0 < TIMEOUT + 4  # every wait of the server has a timeout
    assert "Traceback" not in capfd.readouterr().err
    assert request(port, "GET", "/api/session")[0] == 200  # still serving


def test_host_flag_is_checked(tmp_path, capsys):
    _, _, shot = mini_character(tmp_path / "rig")
    for argv, message in (
            (["--serve", "--host", "bad host"], "--host 'bad host': expected a host name"),
            (["--host", "studio-pc", "-o", str(tmp_path / "p")], "--host names a host of --serve")):
        assert main(["review", str(shot), *argv]) == 2
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1
    assert not (tmp_path / "p").exists()


def test_allowed_hosts():
    assert server_module.allowed_hosts(8024, ("Studio-PC", "tunnel:9000", "[fe80::1]")) == {
        "127.0.0.1:8024", "localhost:8024", "[::1]:8024", "studio-pc:8024", "tunnel:9000",
        "[fe80::1]:8024"}
    assert "localhost" in server_module.allowed_hosts(80)


def test_unexpected_failure_is_one_line(tmp_path, capfd):
    def broken(_doc):
        raise ZeroDivisionError("division by zero")

    folder = tmp_path / "f"
    folder.mkdir()
    srv = server_module.make_server(folder, {"/api/x": server_module.Endpoint("POST", broken)},
                                    0, quiet=True)
    thread = threading.Thread(target=srv.serve_forever, daemon=True)
    thread.start()
    try:
        answer = request(srv.server_address[1], "POST", "/api/x", b"{}",
                         headers={"Host": f"127.0.0.1:{srv.server_address[1]}"})
    finally:
        srv.shutdown()
        srv.server_close()
    assert answer[0] == 500 and "ZeroDivisionError" in error_of(answer)
    err = capfd.readouterr().err
    assert err == ("sakuga-render: review server: /api/x failed: ZeroDivisionError: division by "
                   "zero\n")


def test_request_limits_are_the_documented_ones():
    # the limits table ("Robustness") is in docs/cli.md, the command line reference
    readme = (Path(__file__).resolve().parents[1] / "docs" / "cli.md").read_text()
    from sakuga_render import limits

    assert f"{limits.MAX_REQUEST_BYTES} bytes" in readme
    assert f"nested at most {limits.MAX_REQUEST_JSON_DEPTH} deep" in readme
    assert f"{limits.REQUEST_TIMEOUT:g} s" in readme


def test_saving_to_the_shot_goes_through_the_same_checks(tmp_path):
    """POST /api/save writes the shot file: a cross-site or form post, a foreign Host or a bad
    body leave it as it was; the page's own request saves."""
    shot_path, shot, rig, folder = _page(tmp_path)
    before = shot_path.read_bytes()
    session = LiveSession(folder, shot.name, rig, shot.motion, shot.settings, scale=0.5,
                          shot_file=shot_path)
    body = json.dumps({"shot": shot.name, "changes": {"koma": "2"}}).encode()
    with serving(session, folder) as port:
        for headers, status in (({"Origin": "http://attacker.example"}, 403),
                                ({"Content-Type": "text/plain"}, 415),
                                ({"Sec-Fetch-Site": "cross-site"}, 403),
                                ({"Host": "attacker.example"}, 403),
                                ({"Content-Length": "-1"}, 400)):
            assert request(port, "POST", "/api/save", body, headers=headers)[0] == status
            assert request(port, "POST", "/api/undo", b"{}", headers=headers)[0] == status
        for bad in (b'{"shot": "mini", "changes": {"koma": 2.5}}', b'{"shot": ["mini"]}',
                    b'{"shot": "mini", "changes": [1]}', b'[' * 5000 + b']' * 5000):
            assert request(port, "POST", "/api/save", bad)[0] == 400
        assert shot_path.read_bytes() == before and not list(tmp_path.rglob("*.bak"))
        answer = request(port, "POST", "/api/save", body,
                         headers={"Origin": f"http://127.0.0.1:{port}"})
        assert answer[0] == 200, answer
    assert json.loads(shot_path.read_text())["sakuga"]["koma"] == 2
