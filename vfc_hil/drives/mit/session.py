"""Start-up and shut-down of MIT mini-cheetah actuators, the lifecycle's steps beside the loop.

An actuator answers every frame it hears with one reply on the master's id, whatever its mode
(`protocols.mit`), and its reply says nothing of its mode: each step is one frame to each
actuator, confirmed by the reply to it. Configure = communication up: exit motor mode (FD) to
each, the frame that leaves an actuator at rest with its commands zeroed whatever it was doing,
and its reply awaited (the actuator is there); the posture is read the same way. Activate =
power up: enter motor mode (FC) to both back to back, then both replies awaited; the loop's
first cycle then starts at once with each actuator's first command: kp = kd = 0 and the hold
torque (the model's gravity at the posture they report) as feed-forward (`MitCyclic.hold`). An
actuator has no brake: in motor mode it produces its commands (zero after the exit) at once, so
the arm hangs on zero torque only from motor mode to that first command. No torque command goes
out before motor mode: an actuator at rest keeps a command and would produce it on entering
motor mode ([KATZ] stm32f4xx_it.c unpacks commands in every mode). A start-up cut short, and
the lifecycle's deactivate, send exit motor mode to every actuator. The cyclic exchange is the
loop's (`protocols.mit_cyclic`). The session reads the bus itself, on the caller's thread, and
only while one of its steps waits, so that `release_bus` has nothing to stop.

No actuator needs feeding while another's reply is awaited: the CAN timeout only zeroes commands
that are zero already.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Final

import can

from ...config import Config
from ..frames import frame
from ..session import POLL_S, BusSession, DriveError, DriveInfo
from . import codec as p
from .cyclic import counts_per_rev
from .settings import settings_of

NO_RATED_TORQUE: Final = float("nan")  # an MIT actuator takes torques in N m: no rated torque


class MitSession(BusSession):
    """The service's side of start-up and shut-down, for the MIT actuators of one arm."""

    def __init__(
        self,
        cfg: Config,
        bus: can.BusABC,
        interrupted: Callable[[], None] = lambda: None,
        waiting: Callable[[str], None] = lambda message: None,
    ) -> None:
        super().__init__(cfg, bus, interrupted, waiting)
        self.settings = settings_of(cfg)
        self._ranges = self.settings.joint_ranges()
        # node -> (its frame's timestamp, its last reply)
        self._replies: dict[int, tuple[float, p.Reply]] = {}

    # --- configure ---------------------------------------------------------------------------
    def configure(self) -> list[DriveInfo]:
        """Exit motor mode to each actuator, its reply awaited for up to drives.boot_timeout_s.
        The controller counts the actuator's rad: counts per revolution = 2 pi * gear ratio."""
        cpr = counts_per_rev(self.settings.gear_ratio)
        infos = []
        for node in self.node_ids:
            self._interrupted()
            self.touched.add(node)
            self._exchange(node, p.EXIT_MOTOR_MODE, "exit motor mode frame", booting=True)
            infos.append(DriveInfo(node, NO_RATED_TORQUE, cpr[self._joint[node]]))
        return infos

    def positions(self) -> list[float]:
        """Each actuator's position in the controller's counts (direction * rad), from its reply
        to an exit motor mode frame: at rest, the frame changes nothing."""
        out = []
        for node in self.node_ids:
            self._interrupted()
            reply = self._exchange(node, p.EXIT_MOTOR_MODE, "exit motor mode frame")
            out.append(self.settings.direction[self._joint[node]] * reply.p)
        return out

    # --- activate / deactivate ---------------------------------------------------------------
    def enable(self, hold_nm: tuple[float, float]) -> None:
        """Enter motor mode to both actuators back to back, then each one's reply awaited within
        mit.state_timeout_s. The hold torque (`hold_nm`) is the loop's: its first cycle starts
        with it as each actuator's first command (`MitCyclic.hold`)."""
        self._interrupted()
        sent = time.time()  # the frames' timestamps are wall-clock time
        for node in self.node_ids:
            self.touched.add(node)
            self._send(node, p.ENTER_MOTOR_MODE, "enter motor mode frame")

        def answered() -> bool:
            return all(
                (got := self._replies.get(n)) is not None and got[0] >= sent for n in self.node_ids
            )

        timeout = self.settings.state_timeout_s
        if not self._wait(answered, timeout):
            node = next(n for n in self.node_ids
                        if (got := self._replies.get(n)) is None or got[0] < sent)  # fmt: skip
            raise DriveError(
                f"drive {node} did not answer an enter motor mode frame within {timeout:g} s"
            )

    def disable_all(self) -> list[str]:
        """Best effort, for a start-up cut short: exit motor mode to every actuator start-up
        touched; returns what failed, one line each. Nothing here raises."""
        return self._exit_all(sorted(self.touched))

    def deactivate(self) -> list[str]:
        """The lifecycle's deactivate: exit motor mode again to every
        actuator, best effort, once the loop's stop is done."""
        return self._exit_all(self.node_ids)

    def _exit_all(self, nodes: tuple[int, ...] | list[int]) -> list[str]:
        failed = []
        for node in nodes:
            try:
                self._send(node, p.EXIT_MOTOR_MODE, "exit motor mode frame")
            except DriveError as exc:
                failed.append(str(exc))
        return failed

    # --- the bus -----------------------------------------------------------------------------
    def _exchange(self, node: int, data: bytes, name: str, booting: bool = False) -> p.Reply:
        """Send `data` to `node` and wait for the reply sent after it: up to
        drives.boot_timeout_s for the first frame of start-up (saying what it waits for once
        the actuator did not answer at once), mit.state_timeout_s otherwise."""
        sent = time.time()  # the frames' timestamps are wall-clock time
        self._send(node, data, name)

        def answered() -> bool:
            got = self._replies.get(node)
            return got is not None and got[0] >= sent

        timeout = self.cfg.drives.boot_timeout_s if booting else self.settings.state_timeout_s
        if booting and not self._wait(answered, POLL_S):
            bus = ", ".join(f"{k}={v}" for k, v in self.cfg.bus.items())
            self._waiting(f"waiting up to {timeout:g} s for drive {node}'s reply (on 0x"
                          f"{p.MASTER_ID:03X}) on the bus ({bus})")  # fmt: skip
            timeout -= POLL_S
        if not self._wait(answered, timeout):
            hint = " (is it powered, on this bus, with this motor id?)" if booting else ""
            total = self.cfg.drives.boot_timeout_s if booting else timeout
            raise DriveError(f"drive {node} did not answer an {name} within {total:g} s{hint}")
        return self._replies[node][1]

    def _send(self, node: int, data: bytes, name: str) -> None:
        self._send_frame(frame(node, data), f"{name} to drive {node}")

    def _take(self, msg: can.Message) -> None:
        """Note a reply of one of our actuators (by the motor id in its byte 0)."""
        if msg.arbitration_id != p.MASTER_ID or msg.is_error_frame or msg.is_remote_frame:
            return
        if msg.is_extended_id:
            return
        try:
            node = p.reply_motor_id(msg.data)
            joint = self._joint.get(node)
            if joint is None:
                return
            reply = p.decode_reply(msg.data, self._ranges[joint])
        except p.MitFrameError:
            return
        self._replies[node] = (msg.timestamp, reply)
