"""The one Ctrl-C rule (docs/cli.md), command by command, with real signals:

* a command that runs until stopped ends on SIGINT or SIGTERM as candump
  does: its summary said, exit 0;
* a command that ends by itself, cut short, says ``interrupted`` and ends by
  the signal (a shell sees 130 or 143), so a script that runs it stops too.

Each finite command is given work that lasts seconds (or a peer that never
answers) and is signalled once it has started it; the ones that finish in
milliseconds whatever their input are interrupted in process."""

from __future__ import annotations

import functools
import os
import pty
import select
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from baldwin.drivers.cli import main
from baldwin.drivers.daemon.server import ControlServer
from baldwin.hil.scan import ScanSpec, generate_scan

from .support.ports import free_port
from .support.processes import Proc, children_of, signal_state
from .support.waits import wait_until
from .test_cli_person import STATUS
from .test_table_cli import MODEL


@pytest.fixture(scope="module")
def long_scan(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 200 s scan at 1 kHz (200 000 frames): seconds of work to decode or fit."""
    path = tmp_path_factory.mktemp("long") / "scan.log"
    generate_scan(MODEL, ScanSpec(rate_deg_s=0.5, duration_s=200.0, seed=5), 0x11).write(path)
    return path


@pytest.fixture
def silent_daemon(tmp_path: Path) -> Iterator[Path]:
    """A Unix socket that takes connections and never answers (a hung daemon)."""
    path = tmp_path / "hung.sock"
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        s.bind(str(path))
        s.listen(8)
        yield path


@pytest.fixture
def streaming_daemon(tmp_path: Path) -> Iterator[Path]:
    """A control server that streams STATUS at 20 Hz."""
    path = tmp_path / "ctl.sock"
    server = ControlServer(str(path), lambda req, trusted: {"ok": True}, lambda: STATUS, 0.05)
    server.start()
    try:
        yield path
    finally:
        server.close()


def has_said(proc: Proc, text: str) -> bool:
    """Whether ``text`` is in the process's stderr or stdout so far."""
    return text in proc.stderr() + proc.out_path.read_text()


def signalled(proc: Proc, signum: int, started: str, timeout: float = 120.0) -> tuple[int, str]:
    """Send ``signum`` once ``started`` is in the process's output; (exit, stderr)."""
    try:
        wait_until(
            lambda: (
                started in proc.stderr() + proc.out_path.read_text()
                or proc.popen.poll() is not None
            ),
            timeout,
            f"{started!r} from {proc.popen.args!r}",
        )
        assert proc.popen.poll() is None, f"ended before the signal: {proc.stderr()}"
        proc.popen.send_signal(signum)
        return proc.wait(60), proc.stderr()
    finally:
        proc.stop()


def started_after(proc: Proc, seconds: float) -> None:
    """Give a command without a word of progress (piped) time to be under way."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        assert proc.popen.poll() is None, f"ended before the signal: {proc.stderr()}"
        time.sleep(0.05)


# -- commands that run until stopped: exit 0 -------------------------------------------------


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_dump_record_sim_daemon_metrics_end_with_0(tmp_path: Path, signum: int) -> None:
    config = tmp_path / "loop.toml"
    config.write_text(
        '[link]\ntransport = "serial"\nurl = "loop://"\n'
        f'[control]\nsocket = "{tmp_path / "d.sock"}"\nstate_file = "{tmp_path / "s.json"}"\n'
    )
    cases = [
        (("dump", "--serial", "loop://"), "", "no frames received on loop://"),
        (("record", str(tmp_path / "x.sercap"), "--serial", "loop://"), "recording ", "recorded 0"),
        (("sim", "--transport", "serial"), "simulator ready", "simulator stopped at"),
        (("daemon", "--config", str(config)), "baldwin daemon: ", "stopped"),
        (
            ("metrics", "--socket", str(tmp_path / "none.sock"), "--port", str(free_port())),
            "metrics of ",
            "metrics exporter stopped",
        ),
    ]
    procs = [Proc(tmp_path, f"p{i}", *args) for i, (args, _, _) in enumerate(cases)]
    try:
        for proc, (args, started, _) in zip(procs, cases, strict=True):
            if started:
                wait_until(
                    functools.partial(has_said, proc, started),
                    120,
                    f"{args[0]} to start: {proc.stderr()}",
                )
            else:
                started_after(proc, 3.0)
        for proc in procs:
            proc.popen.send_signal(signum)
        for proc, (args, _, said) in zip(procs, cases, strict=True):
            code = proc.wait(60)
            text = proc.stderr() + proc.out_path.read_text()
            assert code == 0, f"{args[0]}: {code}: {text}"
            assert said in text and "interrupted" not in text, f"{args[0]}: {text}"
            assert "Traceback" not in text, text
    finally:
        for proc in procs:
            proc.stop()


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_ctl_subscribe_ends_with_0(streaming_daemon: Path, tmp_path: Path, signum: int) -> None:
    proc = Proc(tmp_path, "sub", "ctl", "--socket", str(streaming_daemon), "subscribe")
    code, err = signalled(proc, signum, '"status"')
    assert code == 0, err
    assert err.startswith("subscribe stopped after ") and "interrupted" not in err


@pytest.mark.timeout(240)
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_tango_ends_with_0(tmp_path: Path, signum: int) -> None:
    pytest.importorskip("tango")
    proc = Proc(
        tmp_path, "tango", "tango", "--socket", str(tmp_path / "none.sock"),
        "--device", "test/sig/1", "--nodb", "--port", str(free_port()),
    )  # fmt: skip
    wait_until(lambda: "Ready to accept request" in proc.out_path.read_text() + proc.stderr(),
               180, "the device server")  # fmt: skip
    code, err = signalled(proc, signum, "baldwin tango: ")
    assert code == 0, err
    assert "interrupted" not in err and "Traceback" not in err


def _pty_monitor(socket_path: Path) -> tuple[subprocess.Popen[bytes], int]:
    master, slave = pty.openpty()
    env = {**os.environ, "TERM": "xterm-256color", "COLUMNS": "140", "LINES": "45"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "baldwin", "monitor", "--socket", str(socket_path)],
        stdin=slave,
        stdout=slave,
        stderr=slave,
        env=env,
        start_new_session=True,  # the pty is its controlling terminal, as in a shell
    )
    os.close(slave)
    return proc, master


def _drain(master: int, until: float) -> bytes:
    out = b""
    while time.monotonic() < until:
        ready, _, _ = select.select([master], [], [], 0.1)
        if ready:
            try:
                chunk = os.read(master, 65536)
            except OSError:  # the process ended: the pty's other side is gone
                break
            if not chunk:
                break
            out += chunk
    return out


@pytest.mark.timeout(180)
@pytest.mark.parametrize("how", ["ctrl-c key", "SIGINT", "SIGTERM"])
def test_the_monitor_quits_on_ctrl_c_with_0(streaming_daemon: Path, how: str) -> None:
    pytest.importorskip("textual")
    proc, master = _pty_monitor(streaming_daemon)
    try:
        seen = b""
        deadline = time.monotonic() + 90
        while b"live: " not in seen and time.monotonic() < deadline:
            seen += _drain(master, time.monotonic() + 0.5)
            assert proc.poll() is None, seen[-2000:]
        assert b"live: " in seen, seen[-2000:]  # drawn, and the stream came
        if how == "ctrl-c key":
            os.write(master, b"\x03")  # what the terminal sends for Ctrl-C in raw mode
        else:
            proc.send_signal(signal.SIGINT if how == "SIGINT" else signal.SIGTERM)
        end = time.monotonic() + 30
        while proc.poll() is None and time.monotonic() < end:
            _drain(master, time.monotonic() + 0.2)
        assert proc.wait(5) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
        os.close(master)


# -- commands that end by themselves: interrupted, ended by the signal ---------------------


def expect_cut_short(code: int, err: str, signum: int) -> None:
    assert code == -signum, (code, err)  # killed by the signal: the shell's 128 + signum
    word = "interrupted" if signum == signal.SIGINT else "terminated (SIGTERM)"
    assert err.strip().splitlines()[-1].startswith(word) or word in err, err
    assert "Traceback" not in err, err


@pytest.mark.timeout(300)
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_decode_table_bench_ctl_are_cut_short(
    tmp_path: Path, long_scan: Path, silent_daemon: Path, signum: int
) -> None:
    png = tmp_path / "p.png"
    cases: list[tuple[tuple[str, ...], Any]] = [
        (("decode", str(long_scan)), 1.5),
        (("table", "fit", str(long_scan), "--axis", "az", "-o", str(tmp_path / "t.json")), 1.5),
        (("table", "plot", str(tmp_path / "t0.json"), str(long_scan), "-o", str(png)), 1.5),
        (("ctl", "--socket", str(silent_daemon), "--timeout", "120", "goto", "10", "20"), 2.0),
        (("ctl", "--socket", str(silent_daemon), "calibrate", "az"), 2.0),
        (("bench",), "bench ["),
    ]  # fmt: skip
    main(["table", "fit", str(long_scan), "--axis", "az", "-o", str(tmp_path / "t0.json"),
          "--end", "20"])  # fmt: skip
    # the bench's temporary folders (its work, its daemon's state) where they can be seen
    bench_tmp = tmp_path / "bench-tmp"
    bench_tmp.mkdir()
    bench_env = dict(os.environ, TMPDIR=str(bench_tmp))
    procs = [
        Proc(tmp_path, f"p{i}", *args, env=bench_env if args[0] == "bench" else None)
        for i, (args, _) in enumerate(cases)
    ]
    try:
        for proc, (args, ready) in zip(procs, cases, strict=True):
            if isinstance(ready, str):
                wait_until(functools.partial(has_said, proc, ready), 120, f"{args[0]}: {ready}")
        started_after(procs[0], 2.0)  # every one under way (they started together)
        for proc in procs:
            proc.popen.send_signal(signum)
        for proc in procs:
            code = proc.wait(60)
            expect_cut_short(code, proc.stderr(), signum)
    finally:
        for proc in procs:
            proc.stop()
    assert not (tmp_path / "t.json").exists()  # nothing half-written
    assert not list(tmp_path.glob(".t.json.*.tmp"))
    assert sorted(p.name for p in bench_tmp.iterdir()) == []  # the bench's folders removed


def test_a_shell_script_stops_where_a_command_was_cut_short(
    tmp_path: Path, long_scan: Path
) -> None:
    """bash goes on after a child that exits 130 normally, and stops after one
    killed by SIGINT: the reason the cut-short commands end by the signal."""
    script = (
        f"{sys.executable} -m baldwin decode {long_scan} > /dev/null; "
        f"echo went-on > {tmp_path / 'after'}"
    )
    proc = subprocess.Popen(["bash", "-c", script], start_new_session=True)
    try:
        time.sleep(2.0)
        # (once seen beside two burners: bash went on, exit 0, its child having said
        # "interrupted": the signal states say whether bash could see the signal)
        states = f"bash: {signal_state(proc.pid)}; " + "; ".join(
            f"child {c}: {signal_state(c)}" for c in children_of(proc.pid)
        )
        os.killpg(proc.pid, signal.SIGINT)  # the terminal's Ctrl-C: the whole foreground group
        code = proc.wait(60)
        assert code == -signal.SIGINT, (code, states, (tmp_path / "after").exists())
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
    assert not (tmp_path / "after").exists()


@pytest.mark.parametrize(
    ("args", "target"),
    [
        (("table", "show", "t.json"), "table_cmd.load_table"),
        (("pointing", "correct", "--az", "10", "--el", "20"), "pointing_cmd.CorrectionState"),
        (("pointing", "firstlight", "p.csv"), "pointing_cmd.load_session"),
        (("protocol", "dbc"), "protocol_cmd.generate_dbc"),
    ],
)
def test_the_quick_ones_are_cut_short_too(
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    args: tuple[str, ...],
    target: str,
) -> None:
    """Commands that finish in milliseconds whatever their input: the signal
    arrives while their work runs (a step of it patched to wait for it)."""
    import importlib

    def slow(*a: object, **k: object) -> Any:
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)
        raise AssertionError("the signal did not interrupt the command")

    module, name = target.split(".")
    monkeypatch.setattr(importlib.import_module(f"baldwin.drivers.cli.{module}"), name, slow)
    before = signal.getsignal(signal.SIGTERM)
    assert main(list(args)) == 128 + signal.SIGTERM
    assert capsys.readouterr().err.strip() == "terminated (SIGTERM)"
    assert signal.getsignal(signal.SIGTERM) == before  # the caller's handler back


def test_ctrl_c_while_the_command_loads_is_one_line_not_a_traceback() -> None:
    """SIGINT before any command's own handlers (Python still importing it, a
    second on a busy machine): ``interrupted`` and the end by the signal."""
    code = (
        "import os, signal, sys\n"
        "import baldwin.drivers.cli as cli\n"
        "real = cli.build_parser\n"
        "def slow(*a, **k):\n"
        "    os.kill(os.getpid(), signal.SIGINT)  # what Ctrl-C does mid-import\n"
        "    return real(*a, **k)\n"
        "cli.build_parser = slow\n"
        "sys.argv = ['baldwin', 'dump', '-i', 'virtual']\n"
        "sys.exit(cli.main())\n"
    )
    child = subprocess.Popen(
        [sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        stdout, stderr = child.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        # once seen beside two burners (and never alone): the child ran on as if the
        # signal never came; what the kernel says of its signals tells why
        state = signal_state(child.pid)
        child.kill()
        stdout, stderr = child.communicate(timeout=10)
        pytest.fail(f"the child ran on for 60 s after its SIGINT: {state}; stderr {stderr!r}")
    assert child.returncode == -signal.SIGINT, (child.returncode, stdout, stderr)
    assert stderr == "interrupted\n" and stdout == "", (stdout, stderr)
