"""`gesturelink display` and `demo --display` on the command line: bad input is one line and exit 2; the display's
packages stay out of every other command."""

import subprocess
import sys

CODE = """
import importlib, pkgutil, sys
import edge
for m in pkgutil.walk_packages(edge.__path__, "edge."):
    if not m.name.startswith("edge.display"):
        importlib.import_module(m.name)
print(",".join(sorted(k for k in sys.modules if k.split(".")[0] in ("starlette", "uvicorn"))))
"""


def gesturelink(*args, timeout=60):
    return subprocess.run([sys.executable, "-m", "edge.cli", *args], capture_output=True, text=True, timeout=timeout)


def test_a_bad_bind_address_is_one_line_and_exit_2():
    r = gesturelink("display", "--bind", "localhost")
    assert r.returncode == 2 and "--bind 'localhost': expected HOST:PORT" in r.stderr, r.stderr
    assert r.stderr.strip().count("\n") == 0 and "Traceback" not in r.stderr


def test_a_bad_demo_display_address_is_one_line_and_exit_2(tmp_path):
    r = gesturelink("demo", "--out", tmp_path, "--display", "nowhere")
    assert r.returncode == 2 and "display 'nowhere': expected HOST:PORT" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr


def test_the_display_shows_a_working_example():
    r = gesturelink("display", "--help")
    assert r.returncode == 0 and "Example: gesturelink display --cell cell1" in " ".join(r.stdout.split())


def test_the_run_command_offers_the_hand_stream():
    r = gesturelink("run", "--help")
    assert r.returncode == 0 and "--hand-stream" in r.stdout


def test_no_other_command_loads_the_display_packages():
    r = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == ""


def test_sigint_with_a_browser_connected_exits_at_once(tmp_path):
    """A page streaming (an SSE client connected) must not keep `gesturelink display` up after Ctrl-C."""
    import json
    import signal
    import threading
    import time
    import urllib.request

    from tests.edge.netutil import endpoint, free_port, listening, wait_until

    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "edge.cli", "display", "--bind", f"127.0.0.1:{port}",
                             "--keyboard", "--connect", endpoint()], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        lines: list[str] = []
        threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True).start()
        # the keyboard's login is printed at start, in the URL's fragment
        assert wait_until(lambda: any(f"display: http://127.0.0.1:{port}/#token=" in ln for ln in lines), 30), lines
        assert wait_until(lambda: listening(f"tcp/127.0.0.1:{port}"), 20)  # uvicorn listens on the bound socket
        stream = urllib.request.urlopen(f"http://127.0.0.1:{port}/api/stream", timeout=10)
        assert json.loads(stream.readline()[6:])["cell"] == "cell1"
        assert wait_until(lambda: stream.readline().startswith(b"data: "), 5)  # still streaming
        proc.send_signal(signal.SIGINT)
        t0 = time.monotonic()
        rc = proc.wait(15)  # safety of the rig: a display that hangs is killed by the demo after 20 s
        assert rc in (0, 130) and time.monotonic() - t0 < 10, proc.stdout.read()
        stream.close()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
