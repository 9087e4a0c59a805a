"""scripts/params_doc.py: docs/parameters.md is what the parameter declarations say."""

from dataclasses import replace
import importlib.util
from pathlib import Path
import re

from collidability_ros.core.config.params import (
    CONTROLLER,
    PLANT,
    SCHEMAS,
    SEQUENCER,
    TRACKER,
    NodeSchema,
    ParamSpec,
)
from collidability_ros.nodes.live_parameters import TUNABLE

REPO = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location('params_doc', REPO / 'scripts/params_doc.py')
params_doc = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(params_doc)

_ROW = re.compile(r'^\| `([^`]+)` \| (\w+) \| ([^|]+) \| ([^|]+) \| (.+?) \| (yes|no) \| ')


def _sections(text: str) -> dict[str, list[tuple[str, ...]]]:
    """``node -> rows`` (name, type, default, unit, allowed, live) read off the page."""
    out: dict[str, list[tuple[str, ...]]] = {}
    node = None
    for line in text.splitlines():
        if line.startswith('## '):
            node = line[3:].strip()
            out[node] = []
        match = _ROW.match(line)
        if match:
            out[node].append(tuple(g.strip() for g in match.groups()))
    return out


def test_the_committed_page_is_what_the_code_declares():
    committed = (REPO / 'docs' / 'parameters.md').read_text(encoding='utf-8')
    assert committed == params_doc.render(), (
        'docs/parameters.md differs from the parameter declarations '
        '(collidability_ros/core/config/params.py): regenerate it with '
        f'`{params_doc.COMMAND}` and commit it'
    )


def test_every_node_has_one_row_per_declared_parameter_in_declaration_order():
    sections = _sections(params_doc.render())
    schemas = (*SCHEMAS.values(), SEQUENCER)
    assert list(sections) == [s.node for s in schemas]
    for schema in schemas:
        declared = [s.name.replace('{item}', '<item>') for s in schema.params] + [
            s.name.replace('{item}', '<item>') for _, specs in schema.items for s in specs
        ]
        rows = sections[schema.node]
        assert [row[0] for row in rows] == declared, schema.node
        by_name = dict(zip(declared, rows, strict=True))
        for spec in schema.params:
            row = by_name[spec.name]
            assert row[1] == spec.type
            assert row[5] == ('yes' if spec.name in TUNABLE.get(schema.node, ()) else 'no')


def test_rows_carry_default_unit_and_range_of_the_spec():
    rows = {row[0]: row for row in _sections(params_doc.render())['redundancy_controller']}
    # Independent of the generator's formatting code: the values as a YAML file writes them.
    assert rows['control_rate_hz'][2:5] == ('`1000.0`', 'Hz', 'double > 0')
    assert rows['collidability.phi_max_rad'][3:5] == ('rad', 'double > 0 <= 1.5707')
    assert rows['joint_limits.enabled'][2] == '`true`'
    assert rows['measure'][4] == "one of 'collidability', 'conventional', 'none'"
    assert rows['robot.ee_frame'][2] == "*unset* (`''`)"
    assert rows['kinematic.velocity_limit_rad_s'][2] == '*unset* (`[.nan]`)'
    assert rows['robot.ellipsoids.<item>.frame'][2] == '*required*'
    assert rows['robot.ellipsoids.<item>.semi_axes_m'][3] == 'm'  # not '[a along, b across]'
    assert rows['alpha_measure'][3] == '-'
    plant = {row[0]: row for row in _sections(params_doc.render())['simulated_plant']}
    assert plant['command_timeout_s'][5] == 'yes' and plant['rate_hz'][5] == 'no'


def test_a_changed_declaration_changes_the_page():
    spec = CONTROLLER.spec('alpha_measure')
    changed = replace(spec, default=-0.25, min_value=-1.0)
    params = tuple(changed if s is spec else s for s in CONTROLLER.params)
    schema = NodeSchema(CONTROLLER.node, params, CONTROLLER.items, CONTROLLER.item_when)
    row = {r[0]: r for r in _sections(params_doc.render([schema], {}))['redundancy_controller']}
    assert row['alpha_measure'][2:6] == ('`-0.25`', '-', 'double >= -1', 'no')
    assert params_doc.render([schema]) != params_doc.render([CONTROLLER])


def test_table_cells_escape_markdown():
    spec = ParamSpec('x.names', 'string', 'a|b', 'Items <name>.* of a | b [m].')
    text = params_doc.render([NodeSchema('n', (spec,))], {})
    (row,) = [line for line in text.splitlines() if line.startswith('| `x.names`')]
    assert row.count(' | ') == 6  # seven cells, the pipes inside escaped
    assert '&lt;name>.\\*' in row and "`'a\\|b'`" in row


def test_the_page_names_no_date_or_machine_path():
    text = params_doc.render()
    assert str(REPO) not in text
    assert not re.search(r'\b20\d\d-\d\d-\d\d\b', text)
    assert params_doc.render() == text  # stable from one call to the next
    for schema in (TRACKER, PLANT):
        assert f'## {schema.node}' in text
