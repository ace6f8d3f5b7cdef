"""The browser tests' set-up: Debian's chromium driven by Playwright (never a browser Playwright
downloads), a page that records every request and console error, a screenshot of a failed
test, and the service and `vfc-hil view` as processes of their own, ended by PID."""

from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Generator, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Final
from urllib.parse import urlsplit

import pytest
from playwright.sync_api import (
    Browser,
    ConsoleMessage,
    Page,
    Playwright,
    Request,
    Route,
    sync_playwright,
)

from tests.conftest import CONFIGS, REPO, tolerant
from tests.test_telemetry import free_port

CHROMIUM: Final = Path("/usr/bin/chromium")
# Headless, no sandbox (root in a container), and none of the browser's own traffic: no
# component or safe-browsing updates, no sync, no QUIC probing. Requests of the page itself are
# watched separately (PageWatch).
CHROMIUM_ARGS: Final = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]  # fmt: skip
SCREENSHOTS_ENV: Final = "VFC_HIL_SCREENSHOTS"
LOOPBACK: Final = "127.0.0.1"
VIEWPORT: Final = {"width": 1400, "height": 1000}
URL_TIMEOUT_S: Final = 20.0  # `vfc-hil view` imports zenoh and numpy before it prints its URL
STOP_TIMEOUT_S: Final = 10.0
POLL_S: Final = 0.05
PAGE_RUN_STALL_S: Final = 5.0  # the page's service's stall bound (Arm.run_args)
VIEW_URL: Final = re.compile(r"^vfc-hil view: (http://127\.0\.0\.1:\d+/) ")


@pytest.fixture(scope="session")
def playwright() -> Iterator[Playwright]:
    with sync_playwright() as pw:
        yield pw


@pytest.fixture(scope="session")
def browser(playwright: Playwright) -> Iterator[Browser]:
    # A missing browser is a broken set-up, never a reason to skip (and never to download one).
    if not CHROMIUM.is_file():
        pytest.fail(
            f"{CHROMIUM} is missing: tools/system-packages.sh installs Debian's chromium "
            "(as root; make test runs it)",
            pytrace=False,
        )
    # launch() gives the browser a new, empty profile directory of its own and removes it.
    b = playwright.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
    try:
        yield b
    finally:
        b.close()


def is_loopback(url: str) -> bool:
    """A request that stays on this machine: to 127.0.0.1, or one that goes nowhere (data:)."""
    parts = urlsplit(url)
    return parts.scheme == "data" or (
        parts.scheme in ("http", "https", "ws", "wss") and parts.hostname == LOOPBACK
    )


@dataclass
class PageWatch:
    """A page and what it did: every request's URL, those refused, its console errors."""

    page: Page
    requests: list[str] = field(default_factory=list)
    refused: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)

    def assert_clean(self) -> None:
        assert self.requests, "the page made no request at all"
        assert not self.refused, f"requests that left {LOOPBACK}: {self.refused}"
        assert not self.errors, f"console errors: {self.errors}"


@contextlib.contextmanager
def watched_page(browser: Browser) -> Iterator[PageWatch]:
    """A page in a context of its own whose every request is recorded, and refused unless it
    stays on 127.0.0.1; console errors and uncaught exceptions are recorded too."""
    context = browser.new_context(viewport=VIEWPORT)  # type: ignore[arg-type]
    page = context.new_page()
    w = PageWatch(page)

    def route(r: Route) -> None:
        if is_loopback(r.request.url):
            r.continue_()
        else:
            w.refused.append(r.request.url)
            r.abort()

    def on_console(m: ConsoleMessage) -> None:
        if m.type == "error":
            w.errors.append(f"{m.text} ({m.location.get('url')})")

    def on_request(r: Request) -> None:
        w.requests.append(r.url)

    context.route("**/*", route)
    page.on("request", on_request)
    page.on("console", on_console)
    page.on("pageerror", lambda e: w.errors.append(f"uncaught: {e}"))
    try:
        yield w
    finally:
        context.close()


@pytest.fixture
def watch(browser: Browser) -> Iterator[PageWatch]:
    with watched_page(browser) as w:
        yield w
    # Whatever the test did, nothing may have left the machine.
    assert not w.refused, f"requests that left {LOOPBACK}: {w.refused}"


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(
    item: pytest.Item, call: pytest.CallInfo[None]
) -> Generator[None, pytest.TestReport, pytest.TestReport]:
    """A failed test's page as it was: a screenshot, its path in the failure's report."""
    report = yield
    funcargs = getattr(item, "funcargs", {})
    w = funcargs.get("watch")
    if report.when != "call" or not report.failed or not isinstance(w, PageWatch):
        return report
    if w.page.is_closed():
        return report
    where = os.environ.get(SCREENSHOTS_ENV)
    tmp = funcargs.get("tmp_path")
    directory = Path(where) if where else (Path(tmp) if tmp else Path(tempfile.gettempdir()))
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"{re.sub(r'[^A-Za-z0-9_.-]', '_', item.name)}.png"
    try:
        w.page.screenshot(path=str(path), full_page=True)
        note = f"screenshot of the page: {path}"
    except Exception as exc:  # a screenshot must not hide the failure it is for
        note = f"no screenshot ({exc})"
    report.sections.append(("browser", note))
    return report


@dataclass
class Proc:
    """A process of the test, its stdout and stderr in files."""

    name: str
    popen: subprocess.Popen[bytes]
    stdout: Path
    stderr: Path

    def out(self) -> str:
        return self.stdout.read_text(errors="replace")

    def err(self) -> str:
        return self.stderr.read_text(errors="replace")

    def describe(self) -> str:
        return f"{self.name} (exit {self.popen.poll()}):\n{self.out()}\n{self.err()}"


class Processes:
    """Starts `python -m vfc_hil ...` with this checkout's code; ends each one by its PID."""

    def __init__(self, tmp_path: Path) -> None:
        self.tmp = tmp_path
        self.started: list[Proc] = []
        self.env = dict(os.environ, PYTHONPATH=os.pathsep.join(
            [str(REPO), *filter(None, [os.environ.get("PYTHONPATH")])]))  # fmt: skip

    def start(self, name: str, *args: str) -> Proc:
        stdout, stderr = self.tmp / f"{name}.stdout", self.tmp / f"{name}.stderr"
        with stdout.open("wb") as out, stderr.open("wb") as err:
            popen = subprocess.Popen(
                [sys.executable, "-m", "vfc_hil", *args],
                cwd=self.tmp, env=self.env, stdin=subprocess.DEVNULL, stdout=out, stderr=err,
            )  # fmt: skip
        proc = Proc(name, popen, stdout, stderr)
        self.started.append(proc)
        return proc

    def view(self, *args: str) -> tuple[Proc, str]:
        """`vfc-hil view --port 0 ...` and the URL it prints."""
        proc = self.start("view", "view", "--port", "0", *args)
        deadline = time.monotonic() + URL_TIMEOUT_S
        while time.monotonic() < deadline:
            for line in proc.out().splitlines():
                m = VIEW_URL.match(line)
                if m:
                    return proc, m.group(1)
            assert proc.popen.poll() is None, proc.describe()
            time.sleep(POLL_S)
        raise AssertionError(f"no URL within {URL_TIMEOUT_S} s: {proc.describe()}")

    def stop_all(self) -> None:
        for proc in reversed(self.started):
            p = proc.popen
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
            try:
                p.wait(STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(STOP_TIMEOUT_S)


@pytest.fixture
def procs(tmp_path: Path) -> Iterator[Processes]:
    p = Processes(tmp_path)
    try:
        yield p
    finally:
        p.stop_all()


@dataclass(frozen=True)
class Arm:
    """One test's own service: its Zenoh port, arm name and CAN channel, unique to the test."""

    port: int = field(default_factory=free_port)
    name: str = field(default_factory=lambda: f"arm-{uuid.uuid4().hex[:6]}")
    channel: str = field(default_factory=lambda: f"vfc-test-{uuid.uuid4().hex[:8]}")

    @property
    def endpoint(self) -> str:
        return f"tcp/127.0.0.1:{self.port}"

    def run_args(self, out: Path, *more: str) -> list[str]:
        """The page's service: its runs stop in category 0, as the suite's in-process ones do
        (tests/conftest.py): a controlled stop would lower the arm for half a minute more. Its
        stall bound is longer than the default: it starts beside chromium and the view, on two
        cores, and a start-up starved for 1.75 s once stopped it before its first cycle."""
        return [
            "run", "--config", str(CONFIGS / "arm.yaml"), "--out", str(out), "--no-figures",
            "--set", f"zenoh.listen=['{self.endpoint}']", "--set", f"arm.name={self.name}",
            "--set", f"bus.channel={self.channel}", "--set", "stop.controlled=false",
            "--set", f"loop.stall_timeout_s={PAGE_RUN_STALL_S}", *tolerant(), *more,
        ]  # fmt: skip

    def view_args(self, *more: str) -> list[str]:
        return [
            "--config", str(CONFIGS / "arm.yaml"), "--zenoh-connect", self.endpoint,
            "--set", f"arm.name={self.name}", *more,
        ]  # fmt: skip


@pytest.fixture
def arm() -> Arm:
    return Arm()
