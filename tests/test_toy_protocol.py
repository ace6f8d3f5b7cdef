"""A protocol added from the tests alone, as a third party would add one: its plugin registered
by name (vfc_hil.registry, the entry point group `vfc_hil.protocols` for an installed
one) with its simulated arm (vfc_hil.drives.simulators), and `vfc-hil run --lockstep` drives the
arm through it: start-up, the cyclic loop, the stop, the CAN log's cycles and its description.
Nothing of vfc_hil names it."""

from __future__ import annotations

import json
import math
import threading
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import can
import cantools
import pytest
import yaml

from tests.test_protocol_seam import (
    _COMMAND,
    _FEEDBACK,
    COMMAND_BASE,
    FEEDBACK_BASE,
    IDLE,
    REQUEST_ID,
    RUNNING,
    ToyProtocol,
    quantise,
)
from vfc_hil import registry
from vfc_hil.cli.main import main
from vfc_hil.config import Clock, Config, ConfigError, load_config
from vfc_hil.config.constraints import checks, positive
from vfc_hil.config.json_schema import config_schema
from vfc_hil.drives import simulators
from vfc_hil.drives.dbc import MASTER, dbc_text, message, signal
from vfc_hil.drives.framedesc import FrameContext, describe_frame, result, unknown_frame
from vfc_hil.drives.session import DriveInfo
from vfc_hil.drives.wire import Plant, Wire
from vfc_hil.plant.rigid_body import plant_from_config
from vfc_hil.rundir.canlog import cycle_starts, read_can_log

NAME = "toy-float"
NODES = (1, 2)
HELLO_BASE = 0x50  # + joint: start-up's "where are you" (answered on the feedback id)
ENABLE_BASE = 0x60  # + joint: one byte, RUNNING or IDLE
ANSWER_WAIT_S = 1.0  # the toy section's default
ASKED_WAIT_S = 0.75  # what a run sets it to
DURATION_S = 4.0
SETTLED_M = 1e-3  # the contour error at the run's end: on the circle (it settles within 3 s)


@dataclass(frozen=True)
class ToySettings:
    """The toy's own section of the configuration (`toy-float`), as a third party's is."""

    answer_wait_s: float = field(metadata=checks(positive))


class ToySession:
    """Start-up over the toy frames: each drive says where it is, then is put in RUNNING."""

    def __init__(self, bus: can.BusABC, answer_wait_s: float) -> None:
        self.bus = bus
        self.answer_wait_s = answer_wait_s
        self.send_lock = threading.Lock()
        self.warnings: list[str] = []

    def connect(self) -> None:
        pass

    def configure(self) -> list[DriveInfo]:
        return [DriveInfo(n, 1.0, 1) for n in NODES]  # positions in revolutions

    def positions(self) -> Sequence[float]:
        got: dict[int, float] = {}
        for j in range(len(NODES)):
            self.bus.send(can.Message(arbitration_id=HELLO_BASE + j, is_extended_id=False))
        while len(got) < len(NODES):
            msg = self.bus.recv(self.answer_wait_s)
            assert msg is not None, "a toy drive did not say where it is"
            joint = msg.arbitration_id - FEEDBACK_BASE
            got[joint] = _FEEDBACK.unpack(msg.data)[0] / (2 * math.pi)
        return [got[j] for j in range(len(NODES))]

    def enable(self, hold_nm: tuple[float, float]) -> None:
        for j in range(len(NODES)):
            self.bus.send(_enable(j, RUNNING))

    def release_bus(self) -> None:
        pass

    def disable_all(self) -> list[str]:
        for j in range(len(NODES)):
            self.bus.send(_enable(j, IDLE))
        return []

    def deactivate(self) -> list[str]:
        return []


def _enable(joint: int, mode: int) -> can.Message:
    return can.Message(arbitration_id=ENABLE_BASE + joint, data=bytes([mode]),
                       is_extended_id=False)  # fmt: skip


class ToyPlugin:
    name = NAME
    heartbeat = False
    hold_at_enable = False
    section = ToySettings

    def __init__(self, defaults: Path) -> None:
        self.defaults = defaults
        self.sessions: list[ToySession] = []

    def check(self, cfg: Config, where: Callable[[str], str], source: str) -> None:
        pass

    def session(self, cfg: Config, bus: can.BusABC, interrupted: Any, waiting: Any,
                lockstep: bool) -> ToySession:  # fmt: skip
        session = ToySession(bus, cfg.section(NAME, ToySettings).answer_wait_s)
        self.sessions.append(session)
        return session

    def cyclic(self, cfg: Config, infos: Sequence[DriveInfo], settings: Any,
               hold_nm: tuple[float, float]) -> ToyProtocol:  # fmt: skip
        return ToyProtocol([d.node_id for d in infos])

    def loop_settings(self, cfg: Config, infos: Sequence[DriveInfo]) -> dict[str, Any]:
        return {}

    def longest_call_s(self, cfg: Config) -> float:
        return cfg.section(NAME, ToySettings).answer_wait_s

    def stop_seen_after_s(self, cfg: Config) -> float:
        return 0.0

    def wire(self, cfg: Config) -> Wire:
        return Wire((1.0, 1.0), lambda plant: _revolutions(plant),
                    lambda tau: tuple(quantise(t) for t in tau))  # fmt: skip

    def frame_context(self, cfg: Config) -> None:
        return None

    def describe(self, ctx: FrameContext, msg: can.Message) -> dict[str, Any]:
        if msg.arbitration_id == REQUEST_ID:
            return result("request", None, "request")
        if COMMAND_BASE <= msg.arbitration_id < COMMAND_BASE + len(NODES):
            tau, mode = _COMMAND.unpack(msg.data)
            node = NODES[msg.arbitration_id - COMMAND_BASE]
            return result("command", node, f"command node {node}: {tau:g} N m",
                          {"torque_nm": tau, "mode": mode})  # fmt: skip
        return unknown_frame(msg)

    def cycle_starts(self, ctx: FrameContext, described: Sequence[dict[str, Any]]) -> list[int]:
        return [i for i, d in enumerate(described) if d["kind"] == "request"]

    def dbc(self, cfg: Config) -> str:
        """Its frames as a DBC, built with vfc-hil's helpers as a third party's may be."""
        f32, u8 = 32, 8
        messages = [message(REQUEST_ID, "Request", 0, [], senders=[MASTER])]
        for j, node in enumerate(NODES):
            messages += [
                message(FEEDBACK_BASE + j, f"Feedback_Toy{node}", _FEEDBACK.size, [
                    signal("Position", 0, f32, is_float=True, unit="rad"),
                    signal("State", f32, u8),
                ], senders=[f"Toy{node}"]),
                message(COMMAND_BASE + j, f"Command_Toy{node}", _COMMAND.size, [
                    signal("Torque", 0, f32, is_float=True, unit="N m"),
                    signal("Mode", f32, u8),
                ], senders=[MASTER]),
            ]  # fmt: skip
        return dbc_text(NAME, messages, [MASTER, *(f"Toy{n}" for n in NODES)])


def _revolutions(plant: Plant) -> tuple[float, float]:
    return plant.state[0] / (2 * math.pi), plant.state[1] / (2 * math.pi)


class ToyArm:
    """The toy drives on the in-process bus, stepping the simulated plant: each request is a
    cycle start (lockstep: the plant advances one period under the torque it holds, then each
    drive answers its position as a float32 in rad); a command sets the torque from the next
    cycle on; the enable frame sets the mode, and an idle drive produces none."""

    def __init__(self, cfg: Config, bus: can.BusABC, clock: Clock, *, inline: bool = False) -> None:
        assert clock == "lockstep", "the toy arm runs in lockstep"
        assert inline, "the toy arm answers inside the sender's send"
        self.bus = bus
        self.period = cfg.loop.period_s
        self._plant = plant_from_config(cfg)
        self.truth = None  # no ground truth kept
        self.busy_s = None
        self.mode = [IDLE, IDLE]
        self.tau = [0.0, 0.0]
        self.cycles = 0

    def start(self) -> None:
        self.bus.set_handler(self._on_frame)  # type: ignore[attr-defined]

    def stop(self) -> None:
        self.bus.shutdown()

    def _answer(self, joint: int) -> None:
        data = _FEEDBACK.pack(self._plant.state[joint], self.mode[joint])
        self.bus.send(can.Message(arbitration_id=FEEDBACK_BASE + joint, data=data,
                                  is_extended_id=False))  # fmt: skip

    def _on_frame(self, msg: can.Message) -> None:
        cob = msg.arbitration_id
        if HELLO_BASE <= cob < HELLO_BASE + len(NODES):
            self._answer(cob - HELLO_BASE)
        elif ENABLE_BASE <= cob < ENABLE_BASE + len(NODES):
            self.mode[cob - ENABLE_BASE] = msg.data[0]
        elif COMMAND_BASE <= cob < COMMAND_BASE + len(NODES):
            tau, mode = _COMMAND.unpack(msg.data)
            self.tau[cob - COMMAND_BASE] = tau
            self.mode[cob - COMMAND_BASE] = mode
        elif cob == REQUEST_ID:
            if self.cycles:
                on = [t if m == RUNNING else 0.0 for t, m in zip(self.tau, self.mode, strict=True)]
                self._plant.command((on[0], on[1]))
                self._plant.advance(self.period)
            self.cycles += 1
            for j in range(len(NODES)):
                self._answer(j)


@dataclass
class Toy:
    plugin: ToyPlugin
    arms: list[ToyArm]


@pytest.fixture
def toy(tmp_path: Path) -> Iterator[Toy]:
    """The toy protocol, with its section's defaults file, and its simulated arm registered, as
    the run's arms are kept."""
    defaults = tmp_path / "toy-defaults.yaml"
    defaults.write_text(f"{NAME}:\n  answer_wait_s: {ANSWER_WAIT_S}\n", encoding="utf-8")
    made = Toy(ToyPlugin(defaults), [])

    def arm(cfg: Config, bus: can.BusABC, clock: Clock, *, inline: bool = False) -> ToyArm:
        one = ToyArm(cfg, bus, clock, inline=inline)
        made.arms.append(one)
        return one

    registry.register(made.plugin)
    simulators.register(NAME, arm)
    try:
        yield made
    finally:
        registry.unregister(NAME)
        simulators.unregister(NAME)


def test_a_protocol_registered_from_the_tests_runs_the_arm_in_lockstep(
    tmp_path: Path, toy: Toy
) -> None:
    out, log = tmp_path / "run", tmp_path / "can.log"
    argv = ["run", "--lockstep", "--duration", str(DURATION_S), "--out", str(out),
            "--can-log", str(log), "--no-figures", "--no-telemetry",
            "--set", f"drives.protocol={NAME}", "--set", "stop.controlled=false",
            "--set", "bus.channel=vfc-toy-protocol",
            "--set", f"{NAME}.answer_wait_s={ASKED_WAIT_S}"]  # fmt: skip
    assert main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == "completed"
    assert summary["cycles"] == round(DURATION_S / summary["period_s"])
    # The controller drove the arm onto the circle through the toy frames alone.
    final = summary["contour_error_m"]["final"]
    assert abs(final) < SETTLED_M, final
    (arm,) = toy.arms
    assert arm.cycles > summary["cycles"]  # and the stop's
    assert arm.mode == [IDLE, IDLE]  # the stop reached both drives
    # The toy's own key reached its session, and the run's configuration keeps it.
    assert [s.answer_wait_s for s in toy.plugin.sessions] == [ASKED_WAIT_S]
    kept = yaml.safe_load((out / "config.yaml").read_text(encoding="utf-8"))
    assert kept[NAME] == {"answer_wait_s": ASKED_WAIT_S}
    # The CAN log read back in the toy's terms: every request a cycle start.
    frames = read_can_log(log).frames
    described = [describe_frame(NAME, FrameContext(node_ids=NODES), m) for m in frames]
    starts = cycle_starts(NAME, FrameContext(node_ids=NODES), described)
    assert len(starts) >= summary["cycles"]
    assert {d["kind"] for d in described} >= {"request", "command"}
    # Its DBC beside the log, from its plugin: each command decodes to the torque described.
    assert summary["can_dbc"] == str((tmp_path / "can.dbc").resolve())
    db = cantools.database.load_file(tmp_path / "can.dbc")
    assert isinstance(db, cantools.database.can.Database)
    commands = [(m, d) for m, d in zip(frames, described, strict=True) if d["kind"] == "command"]
    assert commands
    for msg, d in commands:
        got = db.decode_message(msg.arbitration_id, bytes(msg.data))
        assert isinstance(got, dict)
        assert (got["Torque"], got["Mode"]) == (d["values"]["torque_nm"], d["values"]["mode"])


def test_a_third_party_protocols_keys_are_checked_as_the_services_are(toy: Toy) -> None:
    """Its section's defaults come from its plugin; a key it does not have, or a value its
    constraints refuse, is the configuration's error with the key's path."""
    cfg = load_config(None, [f"drives.protocol={NAME}"])
    assert cfg.section(NAME, ToySettings) == ToySettings(ANSWER_WAIT_S)
    with pytest.raises(ConfigError, match=rf"{NAME}\.answer_wait_s: must be > 0"):
        load_config(None, [f"{NAME}.answer_wait_s=0"])
    with pytest.raises(ConfigError, match=rf"{NAME}\.answer_wait: unknown key"):
        load_config(None, [f"{NAME}.answer_wait=1"])


def test_a_third_party_protocols_section_is_in_the_configuration_schema(toy: Toy) -> None:
    """By its name, among the protocols' after drives, from its section's dataclass and its
    defaults file; and a protocol drives.protocol may name."""
    sections = config_schema()["properties"]
    names = list(sections)
    protocols = names[names.index("drives") + 1 : names.index("simulator")]
    assert protocols == ["cia402", "mit", "odrive", NAME]
    assert sections[NAME] == {
        "type": "object",
        "properties": {
            "answer_wait_s": {"type": "number", "exclusiveMinimum": 0, "default": ANSWER_WAIT_S}
        },
        "additionalProperties": False,
    }
    assert NAME in sections["drives"]["properties"]["protocol"]["enum"]


def test_a_protocol_nobody_registered_is_a_configuration_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["simulate", "--duration", "0.1", "--out", str(tmp_path / "run"),
            "--set", "drives.protocol=canopen-fd"]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "drives.protocol: must be one of 'cia402', 'mit', 'odrive'" in err, err


def test_an_installed_protocol_that_does_not_load_is_named(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """A third party's entry point whose import fails: one line that names it, exit 2, and no
    traceback (every configuration asks each installed protocol for its section)."""
    dist = tmp_path / "vfc_hil_broken-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: vfc-hil-broken\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(
        f"[{registry.GROUP}]\nbroken = vfc_hil_no_such_module.plugin:PLUGIN\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(registry, "_found", None)  # the entry points looked for afresh
    argv = ["simulate", "--duration", "0.1", "--out", str(tmp_path / "run")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "the drive protocol 'broken' (vfc_hil_no_such_module.plugin:PLUGIN" in err, err
    assert "ModuleNotFoundError" in err, err
    assert "Traceback" not in err, err
    assert not (tmp_path / "run").exists()


def test_a_protocol_named_as_a_section_of_the_service_is_refused(tmp_path: Path) -> None:
    """Its section would stand where `loop`'s does: a configuration error, not one shadowing
    the other."""
    plugin = ToyPlugin(tmp_path / "unused.yaml")
    plugin.name = "loop"
    registry.register(plugin)
    try:
        with pytest.raises(ConfigError, match="loop: is a section of the service's own"):
            load_config(None)
    finally:
        registry.unregister("loop")
