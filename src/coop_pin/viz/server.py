"""A meshcat server on 127.0.0.1 only, started as a subprocess and always shut down.

meshcat 0.3.2's own ``Visualizer()`` starts ``meshcat.servers.zmqserver``, whose ZMQ socket
binds 127.0.0.1 but whose web server (tornado ``Application.listen(port)``) binds every
interface, and whose ``Visualizer.close()`` raises (``ViewerWindow`` has no ``close``).
:class:`MeshcatServer` runs the same bridge with the web server bound to 127.0.0.1
(``python -m coop_pin.viz.server``), connects a ``meshcat.Visualizer`` to it, and on
:meth:`~MeshcatServer.close` (or leaving the ``with`` block, or interpreter exit) kills the
process and waits for it. Nothing here calls ``get_image()`` or ``wait()``, which block
forever without a browser.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import select
import subprocess
import sys
import tempfile
import time

import meshcat

from coop_pin.model.errors import ServerStartError

HOST = "127.0.0.1"
START_TIMEOUT_S = 30.0


class MeshcatServer:
    """A local meshcat server process and a Visualizer connected to it.

    Use as a context manager::

        with MeshcatServer() as server:
            scene = SystemScene(system, server.vis)
            print(server.web_url)   # open in a browser

    Attributes
    ----------
    vis : meshcat.Visualizer
    zmq_url, web_url : str
        ``tcp://127.0.0.1:PORT`` and ``http://127.0.0.1:PORT/static/``.
    proc : subprocess.Popen
    """

    def __init__(self):
        self._stderr = tempfile.TemporaryFile()  # a file, not a pipe: a long session cannot fill it up
        self.proc = subprocess.Popen(
            [sys.executable, "-u", "-m", "coop_pin.viz.server"],
            stdout=subprocess.PIPE, stderr=self._stderr, env=_child_env(), start_new_session=True,
        )
        atexit.register(self.close)
        try:
            self.zmq_url, self.web_url = self._read_urls()
            with open(os.devnull, "w") as devnull, contextlib.redirect_stdout(devnull):
                self.vis = meshcat.Visualizer(zmq_url=self.zmq_url)
        except BaseException:
            self.close()
            raise

    def _read_urls(self) -> tuple[str, str]:
        """The two ``key=value`` lines the server prints first, within :data:`START_TIMEOUT_S`;
        else :class:`~coop_pin.model.errors.ServerStartError` (the caller kills the process)."""
        fd, text, deadline = self.proc.stdout.fileno(), b"", time.monotonic() + START_TIMEOUT_S
        urls: dict[str, str] = {}
        while len(urls) < 2:
            if not select.select([fd], [], [], max(0.0, deadline - time.monotonic()))[0]:
                raise ServerStartError(None, "", START_TIMEOUT_S)
            chunk = os.read(fd, 4096)
            if not chunk:
                self.proc.wait()
                self._stderr.seek(0)
                err = self._stderr.read().decode("utf-8", "replace")[-2000:]
                raise ServerStartError(self.proc.returncode, err, START_TIMEOUT_S)
            text += chunk
            for line in text.decode("utf-8", "replace").splitlines()[: text.count(b"\n")]:
                key, _, value = line.strip().partition("=")
                if key in ("zmq_url", "web_url"):
                    urls[key] = value
        return urls["zmq_url"], urls["web_url"]

    @property
    def running(self) -> bool:
        """Whether the server process is still alive."""
        return self.proc.poll() is None

    def close(self) -> None:
        """Close the ZMQ socket, kill the server process and reap it (idempotent)."""
        vis = getattr(self, "vis", None)
        if vis is not None:
            vis.window.zmq_socket.close(linger=0)
            self.vis = None
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()
        self.proc.stdout.close()
        self._stderr.close()
        atexit.unregister(self.close)

    def __enter__(self) -> MeshcatServer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@contextlib.contextmanager
def visualizer(vis: meshcat.Visualizer | None = None):
    """Yield ``vis`` untouched when given, else a new local server's Visualizer, shut down after.

    The caller's own Visualizer (and its server) is reused and left running.
    """
    if vis is not None:
        yield vis
        return
    with MeshcatServer() as server:
        print(f"meshcat: open {server.web_url}")
        yield server.vis


def _child_env() -> dict[str, str]:
    """The parent's environment with its import path, so the child finds coop_pin and meshcat."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
    return env


def _serve() -> None:
    """Run meshcat's ZMQ/websocket bridge with its web server bound to :data:`HOST`."""
    from meshcat.servers import zmqserver

    class LocalBridge(zmqserver.ZMQWebSocketBridge):
        def make_app(self):
            app = super().make_app()
            listen = app.listen
            app.listen = lambda port, **kwargs: listen(port, address=HOST, **kwargs)
            return app

    bridge = LocalBridge(host=HOST)
    print(f"zmq_url={bridge.zmq_url}")
    print(f"web_url={bridge.web_url}")
    bridge.run()


if __name__ == "__main__":
    _serve()
