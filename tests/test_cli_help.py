"""Each command line's ``--help``: its description is the first paragraph of its module's
docstring, whole (it was the first line, cut mid-sentence: "Real flight data end to end:
Slocum logs in, speed through water out, scored against a"), and ``python -m
glider_bag.layout`` takes ``--help`` as help, not as the name of the file to write."""

import importlib
import json

import pytest

#: (module, its function that parses the command line).
CLIS = [
    ('glider_bringup.plot_plan_view', 'main'), ('glider_bringup.demo', 'parse_args'),
    ('glider_bringup.real_flight', 'main'), ('glider_bringup.speed_through_water', 'main'),
    ('glider_bag.replay', 'parse_args'), ('glider_bag.repair', 'main'),
    ('glider_bag.slocum_import', 'parse_args'), ('glider_sim.cli', 'main'),
    ('glider_estimator.flight_calibrate', 'parse_args'), ('glider_dynamics.cli', 'main'),
]


@pytest.mark.parametrize('module, function', CLIS, ids=[m for m, _ in CLIS])
def test_help_describes_the_command_in_a_whole_paragraph(module, function, capsys):
    mod = importlib.import_module(module)
    with pytest.raises(SystemExit) as exc:
        getattr(mod, function)(['--help'])
    assert exc.value.code == 0
    shown = ' '.join(capsys.readouterr().out.split())
    first = ' '.join(mod.__doc__.split('\n\n')[0].split())
    assert first.endswith(('.', '.``')), first          # a whole sentence ...
    assert first in shown, shown                        # ... and all of it shown


def test_the_layout_command_takes_help_as_help_and_names_a_file_it_cannot_write(
        tmp_path, monkeypatch, capsys):
    from glider_bag import layout
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exc:
        layout.main(['--help'])
    assert exc.value.code == 0 and list(tmp_path.iterdir()) == []
    assert 'Foxglove layout' in capsys.readouterr().out
    assert layout.main(['out.json']) == 0
    assert json.loads((tmp_path / 'out.json').read_text()) == json.loads(layout.text())
    assert layout.main([str(tmp_path / 'no' / 'such.json')]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err == [f'python -m glider_bag.layout: error: cannot write '
                   f'{tmp_path}/no/such.json: No such file or directory']
