"""`cpsph explore` answers only its own page: the real server, spoken to over its own websocket protocol.

One server (a subprocess, the way a user starts it) serves one named case file. The tests open its socket
from another Origin and without the token (both refused at the handshake), with the token but a wrong
wslink secret (no method runs), and then as the page does, sending case names through the page's state:
a path outside the cases it was started with is refused with nothing opened (an audit hook in the server
reports every ``open`` of the test's files), whether or not that path exists, while the named file runs.
"""

from __future__ import annotations

import asyncio
import os
import re
import socket
import subprocess
import sys
import threading
import time

import pytest

aiohttp = pytest.importorskip("aiohttp")
msgpack = pytest.importorskip("msgpack")
pytest.importorskip("trame")
pytest.importorskip("trame_pyvista")

# the server under an audit hook: every open() of a path with MARKER in it is written to stderr (os.write
# opens nothing itself, so the hook cannot report its own writes)
DRIVER = """
import os, sys
marker = sys.argv[1]
def hook(event, args):
    if event == "open" and args and marker in str(args[0]):
        os.write(2, ("OPENED " + str(args[0]) + "\\n").encode())
sys.addaudithook(hook)
import secrets
secrets.token_urlsafe = lambda nbytes=None: "-" + "x" * 31  # a token starting with "-" (1 in 64 do): still served
from cpsph.tools.cli import main
sys.exit(main(sys.argv[2:]))
"""
MARKER = "cpsph-outside-marker"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    from cpsph.problem.case import builtin_text

    root = tmp_path_factory.mktemp("explore")
    text = builtin_text("dirichlet-constant")
    served = root / "served.toml"
    served.write_text(text)
    outside = root / f"{MARKER}-exists.toml"  # a valid case: were it read, it would run
    outside.write_text(text)
    missing = root / f"{MARKER}-missing.toml"
    port = free_port()
    env = {**os.environ, "CPSPH_CACHE": str(root / "cache"), "VTK_DEFAULT_OPENGL_WINDOW": "vtkEGLRenderWindow"}
    proc = subprocess.Popen([sys.executable, "-c", DRIVER, MARKER, "explore", str(served), "--port", str(port)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)  # fmt: skip
    lines, err = [], []
    threading.Thread(target=lambda: err.extend(proc.stderr), daemon=True).start()
    reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
    reader.start()
    deadline = time.monotonic() + 120
    url = None
    while url is None and time.monotonic() < deadline and proc.poll() is None:
        url = next((m for m in (re.search(r"http://\S+\?token=\S+", x) for x in lines) if m), None)
        time.sleep(0.1)
    if url is None:
        proc.kill()
        pytest.fail(f"cpsph explore did not print its URL: {''.join(lines)} {''.join(err)}")
    token = url.group(0).split("token=")[1]
    yield {"port": port, "token": token, "served": served, "outside": outside, "missing": missing, "err": err,
           "proc": proc}  # fmt: skip
    proc.terminate()
    try:
        proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()


class Wslink:
    """The few wslink calls the page makes: hello, then RPCs, each answered by its id."""

    def __init__(self, ws):
        from wslink.chunking import UnChunker

        self.ws, self.unchunk, self.n = ws, UnChunker(), 0
        self.unchunk.set_max_message_size(1 << 30)
        self.client = "c0"

    async def call(self, method, args=(), rpcid=None):
        from wslink.chunking import generate_chunks

        self.n += 1
        rpcid = rpcid or f"rpc:{self.client}:{self.n}"
        packed = msgpack.packb({"wslink": "1.0", "id": rpcid, "method": method, "args": list(args), "kwargs": {}})
        for chunk in generate_chunks(packed, 0):
            await self.ws.send_bytes(chunk)
        while True:
            msg = await asyncio.wait_for(self.ws.receive(), 30)
            assert msg.type == aiohttp.WSMsgType.BINARY, msg
            full = self.unchunk.process_chunk(msg.data)
            if full is not None and full.get("id") == rpcid:
                return full

    async def hello(self, secret):
        reply = await self.call("wslink.hello", [{"secret": secret}], rpcid="system:c0:0")
        if "result" in reply:
            self.client = reply["result"]["clientID"]
        return reply


def talk(server, coroutine, *, origin=None, cookie=True):
    """Run ``coroutine(Wslink)`` on a socket opened with ``origin`` (default the server's own) and the token's
    cookie (or none); the handshake's refusal comes back as ``aiohttp.WSServerHandshakeError``."""
    port, token = server["port"], server["token"]
    origin = origin or f"http://127.0.0.1:{port}"

    async def main():
        cookies = {"cpsph-explore-token": token} if cookie else {}
        async with aiohttp.ClientSession(cookies=cookies) as session:
            async with session.ws_connect(f"ws://127.0.0.1:{port}/ws", headers={"Origin": origin}) as ws:
                return await coroutine(Wslink(ws))

    return asyncio.run(main())


async def _nothing(link):
    return "opened"


@pytest.mark.parametrize("origin", ["http://evil.example", "http://localhost:1", "null"])
def test_socket_from_another_origin_is_refused(server, origin):
    with pytest.raises(aiohttp.WSServerHandshakeError) as info:
        talk(server, _nothing, origin=origin)
    assert info.value.status == 403


def test_socket_without_the_token_is_refused(server):
    with pytest.raises(aiohttp.WSServerHandshakeError) as info:
        talk(server, _nothing, cookie=False)
    assert info.value.status == 403
    assert talk(server, _nothing) == "opened"  # the same request with the token's cookie opens


def test_page_needs_the_token(server):
    import urllib.error
    import urllib.request

    port, token = server["port"], server["token"]
    for url in (f"http://127.0.0.1:{port}/", f"http://127.0.0.1:{port}/index.html", f"http://127.0.0.1:{port}/?token=x"):
        with pytest.raises(urllib.error.HTTPError) as info:
            urllib.request.urlopen(url, timeout=10)
        assert info.value.code == 403
    browser = urllib.request.build_opener(urllib.request.HTTPCookieProcessor())  # keeps the cookie, as a browser
    with browser.open(f"http://127.0.0.1:{port}/?token={token}", timeout=10) as page:  # on to the page
        assert page.status == 200 and b"<html" in page.read().lower()
    rebound = urllib.request.Request(f"http://127.0.0.1:{port}/?token={token}", headers={"Host": f"evil.example:{port}"})
    with pytest.raises(urllib.error.HTTPError) as info:  # a DNS name rebound to 127.0.0.1
        urllib.request.urlopen(rebound, timeout=10)
    assert info.value.code == 403


def test_wrong_secret_runs_nothing(server):
    async def go(link):
        hello = await link.hello("wslink-secret")  # trame's default secret, not this server's
        state = await link.call("trame.state.get")
        return hello, state

    hello, state = talk(server, go)
    assert "error" in hello and "error" in state and "result" not in state


def _run_choice(server, choice):
    """As the page: set the case through the state, press Run, read the status until it settles."""

    async def go(link):
        assert "result" in await link.hello(server["token"])
        await link.call("trame.state.update", [[{"key": "case_choice", "value": choice}, {"key": "n", "value": 5}]])
        await link.call("trame.trigger", ["cpsph_run", [], {}])
        deadline = time.monotonic() + 120
        while True:
            status = (await link.call("trame.state.get"))["result"]["state"]["status"]
            if not status.startswith(("running", "ready")) or time.monotonic() > deadline:
                return status
            await asyncio.sleep(0.2)

    return talk(server, go)


def test_case_outside_the_served_ones_is_refused_unopened(server):
    refused = {}
    for key in ("outside", "missing"):
        path = str(server[key])
        status = _run_choice(server, path)
        assert status.startswith("error: case: ") and "not one of the cases this explorer was started with" in status
        refused[key] = status.replace(path, "PATH")
    assert refused["outside"] == refused["missing"]  # the same words: no telling which files exist
    assert _run_choice(server, ["not", "a", "name"]).startswith("error: case: ")
    time.sleep(0.5)  # the server's stderr reader
    assert not [line for line in server["err"] if line.startswith("OPENED")], server["err"]
    assert server["proc"].poll() is None  # still serving


def test_served_case_runs_and_fractional_n_is_refused(server):
    async def go(link, n):
        assert "result" in await link.hello(server["token"])
        await link.call("trame.state.update", [[{"key": "case_choice", "value": str(server["served"])},
                                                {"key": "n", "value": n}]])  # fmt: skip
        await link.call("trame.trigger", ["cpsph_run", [], {}])
        deadline = time.monotonic() + 120
        while True:
            status = (await link.call("trame.state.get"))["result"]["state"]["status"]
            if not status.startswith(("running", "ready")) or time.monotonic() > deadline:
                return status
            await asyncio.sleep(0.2)

    assert talk(server, lambda link: go(link, "2.5")) == "error: n: must be an integer >= 1, got '2.5'"
    status = talk(server, lambda link: go(link, 5))
    assert status.startswith("done: dirichlet-constant") and "n = 5" in status, status


def test_served_cases_are_the_named_ones_and_the_builtins(tmp_path):
    from cpsph.errors import CaseError
    from cpsph.problem.case import builtin_names, builtin_text
    from cpsph.viz.served import allowed_cases, resolve_case

    (tmp_path / "a.toml").write_text(builtin_text("dirichlet-constant"))
    (tmp_path / "b.toml").write_text(builtin_text("dirichlet-constant"))
    (tmp_path / "notes.txt").write_text("not a case")
    allowed = allowed_cases([str(tmp_path)])
    assert list(allowed)[:2] == [str(tmp_path / "a.toml"), str(tmp_path / "b.toml")]
    assert set(list(allowed)[2:]) == set(builtin_names())
    assert resolve_case(str(tmp_path / "a.toml"), allowed) == str((tmp_path / "a.toml").resolve())
    for bad in (str(tmp_path / "notes.txt"), "/etc/passwd", "../a.toml", None, 3, {"case": "fgm"}):
        with pytest.raises(CaseError, match="not one of the cases"):
            resolve_case(bad, allowed)
    with pytest.raises(CaseError, match="not a built-in case"):
        allowed_cases([str(tmp_path / "nothing-here.toml")])


def test_host_other_than_loopback_warns(monkeypatch, capsys):
    import cpsph.viz.app as app

    seen = {}

    class Fake:
        class controller:  # noqa: N801
            on_server_bind = on_server_ready = type("Hooks", (), {"add": staticmethod(lambda fn: None)})

        @staticmethod
        def start(**kw):
            seen.update(kw)

    monkeypatch.setattr("cpsph.viz.app_page.build", lambda *a, **k: Fake)
    app.case_explorer(None, port=8999, host="0.0.0.0")
    assert seen["host"] == "0.0.0.0"
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "warning: serving on 0.0.0.0" in err[0]
    app.case_explorer(None, port=8999)
    assert seen["host"] == "127.0.0.1" and capsys.readouterr().err == ""
