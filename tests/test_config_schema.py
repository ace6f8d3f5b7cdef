"""The JSON Schema of a configuration file (vfc_hil.config.json_schema): the shipped copy is the
generated one, every shipped configuration and defaults file passes it, the files the loader
refuses it refuses too, and `vfc-hil configs schema` prints or writes it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, cast

import jsonschema
import pytest
import yaml

from tests.conftest import CONFIGS, REPO, config_files
from vfc_hil.cli.main import main
from vfc_hil.config import ConfigError, load_config, shipped
from vfc_hil.config.comments import header, key_comments
from vfc_hil.config.json_schema import DRAFT, FILE_NAME, config_schema, schema_text
from vfc_hil.config.loading import YamlLoader

SHIPPED_SCHEMA = CONFIGS / FILE_NAME
REGENERATE = f"vfc-hil configs schema --out configs/{FILE_NAME}"
DEFAULTS_FILES = [
    REPO / "vfc_hil" / "defaults.yaml",
    *sorted((REPO / "vfc_hil" / "drives").glob("*/defaults.yaml")),
]


def _validator() -> jsonschema.Draft202012Validator:
    return jsonschema.Draft202012Validator(config_schema())


def _data(text: str) -> Any:
    """A configuration file's data as the loader reads it (`1e-3` a number)."""
    return yaml.load(text, Loader=YamlLoader)


def test_the_shipped_schema_is_the_generated_one() -> None:
    assert SHIPPED_SCHEMA.read_text(encoding="utf-8") == schema_text(), (
        f"configs/{FILE_NAME} differs from the schema the configuration's types make: "
        f"regenerate it with `{REGENERATE}`"
    )


def test_the_schema_is_a_draft_2020_12_schema() -> None:
    schema = config_schema()
    assert schema["$schema"] == DRAFT == "https://json-schema.org/draft/2020-12/schema"
    jsonschema.Draft202012Validator.check_schema(schema)
    # The keywords draft 7 lacks are left out: the YAML language server implements draft 7.
    text = json.dumps(schema)
    assert '"prefixItems"' not in text
    assert '"$defs"' not in text


@pytest.mark.parametrize("path", config_files(), ids=[p.name for p in config_files()])
def test_each_shipped_config_names_the_schema_and_passes_it(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    assert text.splitlines()[0] == f"# yaml-language-server: $schema={FILE_NAME}"
    assert (path.parent / FILE_NAME).is_file()  # relative to the file, as the server reads it
    _validator().validate(_data(text))


def test_a_suite_names_no_configuration_schema() -> None:
    for name in shipped.suite_names():
        assert "yaml-language-server" not in (CONFIGS / f"{name}.yaml").read_text()


@pytest.mark.parametrize("path", DEFAULTS_FILES, ids=[p.parent.name for p in DEFAULTS_FILES])
def test_the_defaults_pass_the_schema(path: Path) -> None:
    _validator().validate(_data(path.read_text(encoding="utf-8")))


def test_a_run_s_config_yaml_passes_the_schema() -> None:
    """What a run writes beside itself (Config.to_dict) is a configuration file too."""
    cfg = load_config(None, ["controller.two_loop.k=[[30, 1], [1, 20]]",
                             "simulator.inject=['drive-fault:2@1.5']"])  # fmt: skip
    _validator().validate(json.loads(json.dumps(cfg.to_dict())))


# Files that both the loader and the schema refuse: the text, the key the schema names (the
# loader's, or one in it), and the schema's keyword that refuses it at that key.
REFUSED = [
    pytest.param("bogus:\n  x: 1\n", "bogus", "additionalProperties", id="unknown-section"),
    pytest.param("loop:\n  perod_s: 1\n", "loop.perod_s", "additionalProperties",
                 id="unknown-key"),
    pytest.param("loop:\n  period_s: fast\n", "loop.period_s", "type", id="string-for-number"),
    pytest.param("loop:\n  period_s: 0\n", "loop.period_s", "exclusiveMinimum", id="period-zero"),
    pytest.param("loop:\n  realtime_priority: 100\n", "loop.realtime_priority", "maximum",
                 id="priority-100"),
    pytest.param("loop:\n  min_sync_gap_periods: 1\n", "loop.min_sync_gap_periods",
                 "exclusiveMaximum", id="below-one"),
    pytest.param("loop:\n  gc: never\n", "loop.gc", "enum", id="literal"),
    pytest.param("plant:\n  substeps: [4]\n", "plant.substeps", "type", id="list-for-int"),
    pytest.param("field:\n  center_m: [0.3, 0.3, 0.1]\n", "field.center_m", "anyOf",
                 id="three-for-a-pair"),  # a pair, or null (a key of some contours only)
    pytest.param("limits:\n  torque_nm: [150, 15, 1]\n", "limits.torque_nm", "maxItems",
                 id="three-for-a-pair-that-is-no-null"),
    pytest.param("field:\n  radius_m: -1\n", "field.radius_m", "anyOf", id="negative-radius"),
    pytest.param("field:\n  exponent: 2\n  kind: superellipse\n  semi_axes_m: [0.2, 0.1]\n",
                 "field.exponent", "anyOf", id="exponent-two"),
    pytest.param("controller:\n  kind: pid\n", "controller.kind", "enum", id="controller-kind"),
    pytest.param("controller:\n  two_loop:\n    kv: [30, 30, 30]\n", "controller.two_loop.kv",
                 "anyOf", id="gain-of-three"),
    pytest.param("drives:\n  node_ids: [2, 2]\n", "drives.node_ids", "uniqueItems",
                 id="same-node-ids"),
    pytest.param("drives:\n  node_ids: [1, 128]\n", "drives.node_ids", "maximum",
                 id="node-id-128"),
    pytest.param("drives:\n  protocol: canopen\n", "drives.protocol", "enum", id="protocol"),
    pytest.param("simulator:\n  inject: ['drive-fault:2@soon']\n", "simulator.inject",
                 "pattern", id="fault-spec"),
    pytest.param("arm:\n  preset: puma560\n", "arm.preset", "anyOf", id="arm-preset"),
    pytest.param("arm:\n  masses: [1, 2]\n", "arm.masses", "additionalProperties",
                 id="arm-key"),
    pytest.param("plant:\n  arm:\n    name: other\n", "plant.arm.name", "additionalProperties",
                 id="plant-arm-key"),
    pytest.param("cia402:\n  master:\n    quick_stop_option: 3\n",
                 "cia402.master.quick_stop_option", "enum", id="quick-stop-option"),
    pytest.param("mit:\n  preset: [ak80_9, ak60_6]\n", "mit.preset", "enum", id="mit-preset"),
    pytest.param("mit:\n  ranges:\n    tmax: [1, 1]\n", "mit.ranges.tmax",
                 "additionalProperties", id="mit-range-key"),
    pytest.param("mit:\n  ranges:\n    t_max: [1, true]\n", "mit.ranges.t_max", "anyOf",
                 id="mit-range-value"),
    pytest.param("odrive:\n  direction: [1, 0]\n", "odrive.direction", "enum",
                 id="odrive-direction"),
]  # fmt: skip


def _schema_path(error: jsonschema.ValidationError) -> str:
    """The dotted key an error of the schema is at (a list's index left out)."""
    keys = [str(p) for p in error.absolute_path if isinstance(p, str)]
    if error.validator == "additionalProperties":  # about a key of the mapping at the path
        instance, schema = cast(dict[str, Any], error.instance), cast(dict[str, Any], error.schema)
        (extra,) = (k for k in instance if k not in schema["properties"])
        keys.append(extra)
    return ".".join(keys)


@pytest.mark.parametrize(("text", "key", "keyword"), REFUSED)
def test_what_the_loader_refuses_the_schema_refuses(
    tmp_path: Path, text: str, key: str, keyword: str
) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError) as refused:
        load_config(path)
    named = refused.value.path
    assert key == named or key.startswith(named + "."), refused.value
    errors = list(_validator().iter_errors(_data(text)))
    assert [(_schema_path(e), e.validator) for e in errors] == [(key, keyword)], errors


def test_the_bus_takes_python_cans_arguments_in_the_schema_as_in_the_loader() -> None:
    """The bus is handed to can.Bus(**bus): a key its defaults lack is python-can's to judge."""
    text = "bus:\n  interface: socketcan\n  channel: can0\n  bitrate: 1000000\n"
    assert list(_validator().iter_errors(_data(text))) == []
    assert load_config(None, ["bus.bitrate=1000000"]).bus["bitrate"] == 1000000


def test_a_bound_in_the_schema_is_the_constraint_s_own() -> None:
    """Stated once, in the constraint (constraints.Range, Choice), not copied by hand."""
    sections = config_schema()["properties"]
    loop = sections["loop"]["properties"]
    assert loop["realtime_priority"] == {
        "description": loop["realtime_priority"]["description"],
        "type": "integer",
        "minimum": 0,
        "maximum": 99,
        "default": 50,
    }
    assert loop["max_miss_fraction"]["exclusiveMinimum"] == 0
    assert loop["max_miss_fraction"]["exclusiveMaximum"] == 1
    mit = sections["mit"]["properties"]
    assert mit["can_timeout_s"]["exclusiveMinimum"] == 0
    assert mit["can_timeout_s"]["maximum"] == 2.5  # the firmware's 100000 cycles of 25 us
    assert mit["preset"]["items"]["enum"] == ["mini_cheetah", "ak80_9", "ak10_9", "ak70_10"]
    assert sections["cia402"]["properties"]["proof_syncs"]["minimum"] == 2


def test_each_protocol_section_stands_after_drives() -> None:
    assert list(config_schema()["properties"]) == [
        "arm", "field", "controller", "loop", "plant", "limits", "stop", "run", "bus", "drives",
        "cia402", "mit", "odrive", "simulator", "zenoh", "view", "foxglove",
    ]  # fmt: skip


def test_a_gain_is_a_diagonal_pair_or_a_2x2_list() -> None:
    kp = config_schema()["properties"]["controller"]["properties"]["inverse_dynamics"]
    validator = jsonschema.Draft202012Validator(kp["properties"]["kp"])
    assert validator.is_valid([2000, 2000])
    assert validator.is_valid([[30, 1], [1, 20]])
    assert not validator.is_valid([[30, 1], [1]])
    assert not validator.is_valid(2000)


def test_descriptions_and_defaults_are_the_defaults_files() -> None:
    sections = config_schema()["properties"]
    period = sections["loop"]["properties"]["period_s"]
    assert period["description"] == "T: 400 Hz, the paper's sampling rate"
    assert period["default"] == 0.0025
    feedback = sections["cia402"]["properties"]["feedback"]
    assert feedback["description"].startswith(
        "How the service knows that a TPDO answers this cycle's SYNC, and not an earlier one"
    )
    assert feedback["enum"] == ["window", "time-stamp", "sync-echo"]
    assert feedback["default"] == "window"
    assert sections["bus"]["description"] == (
        "handed to python-can's can.Bus(**bus) as it is: any interface works"
    )


def test_comments_are_read_key_by_key() -> None:
    text = (
        "# The file's header, no key's.\n"
        "loop:\n"
        "  # Above the key, at its column,\n"
        "  # on two lines.\n"
        "  period_s: 0.0025   # after it,\n"
        "                     # continued in its column\n"
        "  # a block above the next key\n"
        "  clock: realtime\n"
        "bus:                 # a section's own\n"
        "  channel: x\n"
    )
    assert key_comments(text) == {
        "loop.period_s": "Above the key, at its column, on two lines. after it, continued in its "
        "column",
        "loop.clock": "a block above the next key",
        "bus": "a section's own",
    }
    assert header(text) == "The file's header, no key's."


def test_configs_schema_prints_it(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["configs", "schema"]) == 0
    assert capsys.readouterr().out == schema_text()


def test_configs_schema_out_writes_the_file_whole(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "vfc-hil.schema.json"
    out.write_text("an older one")
    assert main(["configs", "schema", "--out", str(out)]) == 0
    assert out.read_text(encoding="utf-8") == schema_text()
    assert capsys.readouterr().out == f"wrote {out}, the JSON Schema of a configuration file\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == [out.name]  # no temp file left
