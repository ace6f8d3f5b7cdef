"""One root for the errors a user may see (vfc_hil.errors): each family carries its exit code,
and the command line catches the root alone, printing one line."""

from __future__ import annotations

import pytest

from vfc_hil.cli import main as cli
from vfc_hil.config import ConfigError
from vfc_hil.drives.session import DriveError
from vfc_hil.errors import FaultError, UsageError, VfcHilError
from vfc_hil.exitcodes import EXIT_FAULT, EXIT_USAGE
from vfc_hil.rundir.atomic import DiskFault
from vfc_hil.rundir.layout import RunDirError
from vfc_hil.rundir.mcap import ExportError
from vfc_hil.runs.figure_data import FigureError
from vfc_hil.runs.sweep.shared import SweepError
from vfc_hil.runtime.service import BusError, TelemetryUnavailable
from vfc_hil.telemetry.session import TelemetryError
from vfc_hil.view.replay import ReplayError


@pytest.mark.parametrize(
    ("error", "code"),
    [
        (ConfigError, EXIT_USAGE),
        (RunDirError, EXIT_USAGE),
        (ExportError, EXIT_USAGE),
        (FigureError, EXIT_USAGE),
        (SweepError, EXIT_USAGE),
        (TelemetryError, EXIT_USAGE),
        (TelemetryUnavailable, EXIT_USAGE),
        (BusError, EXIT_USAGE),
        (ReplayError, EXIT_USAGE),
        (DiskFault, EXIT_FAULT),
        (DriveError, EXIT_FAULT),
    ],
)
def test_each_family_is_under_the_root_with_its_exit_code(error: type, code: int) -> None:
    assert issubclass(error, VfcHilError)
    assert error.exit_code == code


@pytest.mark.parametrize(("family", "code"), [(UsageError, EXIT_USAGE), (FaultError, EXIT_FAULT)])
def test_the_command_line_catches_the_root_alone(
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    family: type[VfcHilError],
    code: int,
) -> None:
    """A new error of a family, which no handler names, is one line and the family's code."""

    class NewError(family):  # type: ignore[valid-type,misc]
        pass

    def fails(args: object) -> int:
        raise NewError("what went wrong, in one line")

    monkeypatch.setitem(cli.COMMANDS, "configs", fails)
    assert cli.main(["configs", "list"]) == code
    assert capsys.readouterr().err == "vfc-hil: error: what went wrong, in one line\n"
