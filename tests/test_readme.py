"""Every example command in README.md and the docs/ pages it links runs as written, in their order, in one fresh copy of
the checkout: the README first, then the pages in the order of PAGES (a page's examples may use what an earlier one
wrote, as the docs' commands use the README's first run).

Examples are the lines of those files' code blocks that start with `gesturelink`, `printf`, `sed` or `make` (a
trailing backslash continues a line). The long-running services among them (router, controller, display) are started first,
router first, and must be up (its port open, its status queryable declared, its URL printed) before the rest run;
at the end they must stop cleanly on Ctrl-C. Ports 7447 and 8050 are swapped for free ones (the suite may run beside
another). An example is skipped only for the reason its own comment gives (`# after make train`, `# needs a Leap
sensor`, `# on the edge box`, a fragment with `...`, `# with your own config`, `# one-machine cell`), because it is a make target,
`make train`/`make demo`, a drill or a soak (minutes long; tested elsewhere or by design not in `make test`, said
below), or because it reads data/training_set and `make data` has not been run.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.edge.netutil import free_port, wait_until
from tests.packaging.edge_venv import ROOT, fresh_checkout

SERVICES = ("router", "controller", "display")
PORTS = {"7447": free_port(), "8050": free_port()}


# The README, then the docs pages in the order their examples build on each other; every page in docs/ is listed.
PAGES = ("README.md", "docs/commands.md", "docs/display.md", "docs/recognizer.md", "docs/leap.md",
         "docs/benchmark.md", "docs/safety.md", "docs/plant.md")


def examples(pages: tuple[str, ...] = PAGES) -> list[str]:
    out = []
    for page in pages:
        text = (ROOT / page).read_text()
        for block in re.findall(r"^```[a-z]*\n(.*?)^```", text, re.S | re.M):
            for line in block.replace("\\\n", " ").splitlines():
                if line.startswith(("gesturelink ", "printf ", "sed ", "make ")):
                    out.append(" ".join(line.split()))
    return out


def skip_reason(example: str) -> str | None:
    command, _, comment = example.partition(" # ")
    words = command.split()
    for marker, why in (("after make train", "needs `make train` (it writes data/splits)"),
                        ("needs a Leap sensor", "needs a Leap sensor"),
                        ("on the edge box", "needs the plant: a Leap sensor, certificates in /etc/gesturelink"),
                        ("(a fragment)", "a fragment, not a whole command"),
                        ("with your own config", "needs a config file of the reader's own"),
                        ("one-machine cell", "binds the cell spec's ports (7447, 8050); tests/deploy/test_deploy_cell.py "
                                             "starts the same commands from deploy cell's output on free ports")):
        if marker in comment:
            return why
    if words[0] == "make":
        return "a make target (make test is this suite; make demo runs in tests/edge/test_demo.py)"
    if words[:2] == ["gesturelink", "train"]:
        return "= make train: about 100 minutes on 2 cores"
    if words[:2] == ["gesturelink", "demo"]:
        return "= make demo: the same command runs in tests/edge/test_demo.py"
    if words[:2] == ["gesturelink", "drill"]:
        return "a safety drill: minutes of real processes; tests/edge/test_drill.py runs each with fewer trials"
    if words[:2] == ["gesturelink", "soak"]:
        return "a soak runs for minutes by design (make soak); not part of make test"
    if "data/training_set" in command and not (ROOT / "data" / "training_set").is_dir():
        return "reads data/training_set: run `make data`"
    return None


def is_service(example: str) -> bool:
    words = example.split()
    return words[0] == "gesturelink" and words[1] in SERVICES and "--duration" not in words


def as_run(example: str) -> str:
    command = example.partition(" # ")[0]
    for port, free in PORTS.items():
        command = command.replace(f":{port}", f":{free}")
    return command


ALL = examples()
ONE_SHOT = [e for e in ALL if not is_service(e)]


@pytest.fixture(scope="module")
def checkout(tmp_path_factory):
    """A fresh copy of the checkout (data/ linked in when `make data` has run), and the README's services in it."""
    root = fresh_checkout(tmp_path_factory.mktemp("readme") / "gesturelink")
    if (ROOT / "data").is_dir():
        (root / "data").symlink_to(ROOT / "data")
    (root / "runs").mkdir()
    env = {**os.environ, "PYTHONPATH": str(root), "PATH": f"{Path(sys.executable).parent}:{os.environ['PATH']}"}
    services = []
    try:
        for example in sorted((e for e in ALL if is_service(e) and not skip_reason(e)),
                              key=lambda e: e.split()[1] != "router"):
            log = root / "runs" / f"service-{len(services)}-{example.split()[1]}.log"
            proc = subprocess.Popen(["bash", "-c", f"exec {as_run(example)}"], cwd=root, env=env,
                                    stdout=log.open("w"), stderr=subprocess.STDOUT, start_new_session=True)
            services.append((example, proc, log))
            assert wait_until(lambda: proc.poll() is not None or _up(example, log), 60), f"{example}: not up"
            assert proc.poll() is None, f"{example} exited: {log.read_text()[-2000:]}"
        yield root, env, services
    finally:
        for _, proc, _ in reversed(services):
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGINT)
        for _, proc, _ in services:
            try:
                proc.wait(30)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)


def _up(example: str, log: Path) -> bool:
    text = log.read_text()
    name = example.split()[1]
    if name == "router":
        import socket

        with socket.socket() as s:
            return s.connect_ex(("127.0.0.1", PORTS["7447"])) == 0
    if name == "controller":
        return "Declaring queryable on" in text
    return "http://" in text


def test_the_readme_has_examples_and_services():
    assert len(ONE_SHOT) > 15 and {e.split()[1] for e in ALL if is_service(e)} == set(SERVICES)
    assert sorted(PAGES[1:]) == sorted(f"docs/{p.name}" for p in (ROOT / "docs").glob("*.md"))


def test_the_readme_is_short_and_starts_where_an_integrator_starts():
    readme = (ROOT / "README.md").read_text()
    assert readme.count("\n") < 450
    headings = [h for h in re.findall(r"^## (.*)$", readme, re.M)]
    assert headings[:5] == ["What it is", "`make demo`: the whole system on one machine", "A first run, without a router",
                            "Install an edge box from a built wheel", "A secured cell on one machine, from one spec"]
    assert "source .venv/bin/activate" in readme.split("## ")[0]


def slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation but '-' and '_' dropped, each space a '-'."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


@pytest.mark.parametrize("page", PAGES)
def test_every_link_between_the_pages_lands_on_a_file_and_heading(page):
    source = ROOT / page
    for target, anchor in re.findall(r"\]\(([^)#:\s]*)(?:#([^)\s]*))?\)", source.read_text()):
        path = (source.parent / target).resolve() if target else source
        assert path.exists(), f"{page}: link to {target}, which does not exist"
        if anchor:
            slugs = {slug(h) for h in re.findall(r"^#+ (.*)$", path.read_text(), re.M)}
            assert anchor in slugs, f"{page}: link to {target}#{anchor}, no such heading"


@pytest.mark.parametrize("example", ONE_SHOT, ids=lambda e: e.partition(" # ")[0][:70])
def test_example_runs_as_written(checkout, example):
    reason = skip_reason(example)
    if reason:
        pytest.skip(reason)
    root, env, _ = checkout
    t0 = time.monotonic()
    proc = subprocess.run(["bash", "-c", as_run(example)], cwd=root, env=env, capture_output=True, text=True,
                          timeout=180)
    assert proc.returncode == 0, f"{example}\n{proc.stderr[-3000:]}"
    assert "Traceback" not in proc.stderr
    print(f"{time.monotonic() - t0:5.1f} s  {example}")


def test_the_services_stop_cleanly_on_ctrl_c(checkout):
    _, _, services = checkout
    for example, proc, log in reversed(services):
        assert proc.poll() is None, f"{example} died: {log.read_text()[-2000:]}"
        os.killpg(proc.pid, signal.SIGINT)
        assert proc.wait(30) in (0, 130), f"{example}: {log.read_text()[-2000:]}"
        assert "Traceback" not in log.read_text(), log.read_text()[-2000:]
