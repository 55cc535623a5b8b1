"""The Foxglove layout of the glider topics (config/foxglove_layout.json).

:func:`layout` builds it with foxglove-sdk's typed layout classes (``foxglove.layouts``,
whose keys are generated from Foxglove's panel schemas) and :func:`exported` turns that
into the form the Foxglove app exports and imports ("Layouts > Import from file..."):
``configById`` (each panel's config under ``<kind>!<id>``, its title as
``foxglovePanelTitle``), the ``layout`` tree of binary splits (``first``, ``second``,
``direction``, ``splitPercentage``), ``globalVariables``, ``userNodes`` (user scripts) and
``playbackConfig``.

Panels: the 3-D scene of the live view (hulls, glide path, frames; the camera follows the
estimated body with the ENU frame ``map`` fixed, so depth is down), and plots against the
header stamps of v1/v3 truth against estimate, pitch and glide angle (a user script
computes xi = theta - atan(v3/v1), eq. (10) of Leonard & Graver), depth, the moving mass
and ballast, and the commands. It works for a live view and for a bag opened in Foxglove.

``python -m glider_bag.layout [FILE]`` writes it (default: stdout).
"""

import json
import sys
from typing import Dict, Optional

from foxglove import layouts as fl

NS = '/glider'
TRUTH, ESTIMATE = f'{NS}/truth/state', f'{NS}/estimate/state'
SCENE, TRANSFORMS = f'{NS}/live_view/scene', f'{NS}/live_view/tf'
GLIDE_SCRIPT = '/foxglove_script/glide_angle'
COLORS = {'truth': '#4e98e2', 'estimate': '#f5774d', 'sensor': '#7a7a7a', 'command': '#61cbff'}
#: Panel kinds of the exported form, by panelType of foxglove.layouts.
CLASSIC_KINDS = {'ThreeDee': '3D', 'Plot': 'Plot'}
#: Panel ids (after ``<kind>!``) by title.
PANEL_IDS = {'glider (live view scene)': 'scene', 'v1, v3: truth and estimate': 'velocity',
             'pitch and glide angle': 'angles', 'depth': 'depth',
             'moving mass and ballast': 'masses', 'commands u1, u3 [N], u4 [kg/s]': 'commands'}

GLIDE_ANGLE_SCRIPT = f'''\
// Glide angle xi = theta - alpha, alpha = atan(v3 / v1) (Leonard & Graver 2001, eq. 10),
// in degrees (negative: down), of the truth and of the estimate.
import {{ Input }} from "./types.ts";

export const inputs = ["{TRUTH}", "{ESTIMATE}"];
export const output = "{GLIDE_SCRIPT}";

type Output = {{ header: {{ stamp: {{ sec: number; nsec: number }} }}; truth_deg?: number;
  estimate_deg?: number }};

export default function script(
  event: Input<"{TRUTH}"> | Input<"{ESTIMATE}">,
): Output {{
  const m = event.message;
  const xi = ((m.theta - Math.atan2(m.v3, m.v1)) * 180) / Math.PI;
  const stamp = {{ sec: m.header.stamp.sec, nsec: m.header.stamp.nanosec }};
  return event.topic === "{TRUTH}"
    ? {{ header: {{ stamp }}, truth_deg: xi }}
    : {{ header: {{ stamp }}, estimate_deg: xi }};
}}
'''


def _series(path: str, label: str, color: str, dashed: bool = False) -> fl.PlotSeries:
    return fl.PlotSeries(value=path, label=label, color=COLORS[color], enabled=True,
                         timestamp_method='headerStamp',
                         line_style='dashed' if dashed else None)


def _plot(title: str, y_label: str, *series: fl.PlotSeries) -> fl.PlotPanel:
    return fl.PlotPanel(title=title, config=fl.PlotConfig(
        paths=list(series), show_legend=True, legend_display='floating',
        show_plot_values_in_legend=True, is_synced=True, x_axis_val='timestamp',
        y_axis_label=y_label, show_x_axis_labels=True, show_y_axis_labels=True))


def _truth_estimate(field: str, suffix: str = '') -> list:
    return [_series(f'{TRUTH}.{field}{suffix}', f'{field} truth', 'truth'),
            _series(f'{ESTIMATE}.{field}{suffix}', f'{field} estimate', 'estimate',
                    dashed=True)]


def layout() -> fl.Layout:
    """The layout, as foxglove-sdk builds it."""
    scene = fl.ThreeDeePanel(title='glider (live view scene)', config=fl.ThreeDeeConfig(
        follow_tf='base_link_frd', follow_mode='follow-position', fixed_frame='map',
        camera_state=fl.ThreeDeeCameraState(distance=12.0, perspective=True, phi=75.0,
                                            theta_offset=90.0, fovy=45.0, near=0.1,
                                            far=5000.0),
        scene=fl.BaseRendererSceneSettings(transforms=fl.BaseRendererTransforms(
            show_label=True, axis_size=0.5)),
        topics={SCENE: fl.BaseRendererSceneUpdateTopicSettings(visible=True)}))
    velocity = _plot('v1, v3: truth and estimate', 'velocity [m/s]',
                     *_truth_estimate('v1'), *_truth_estimate('v3'))
    angles = _plot('pitch and glide angle', 'angle [deg]',
                   *_truth_estimate('theta', '.@degrees'),
                   _series(f'{GLIDE_SCRIPT}.truth_deg', 'glide angle truth', 'truth'),
                   _series(f'{GLIDE_SCRIPT}.estimate_deg', 'glide angle estimate', 'estimate',
                           dashed=True),
                   _series(f'{NS}/control/glide_path.xi_d.@degrees', 'glide angle commanded',
                           'command'))
    depth = _plot('depth', 'z [m] (down)', *_truth_estimate('z'),
                  _series(f'{NS}/sensors/depth.z', 'z sensor', 'sensor'))
    masses = _plot('moving mass and ballast', '[m], [kg]',
                   *_truth_estimate('rp1'),
                   _series(f'{NS}/sensors/moving_mass.rp1', 'rp1 sensor', 'sensor'),
                   *_truth_estimate('mb'),
                   _series(f'{NS}/sensors/ballast.mb', 'mb sensor', 'sensor'))
    commands = _plot('commands u1, u3 [N], u4 [kg/s]', 'command',
                     *(_series(f'{NS}/control/command.{u}', u, 'command', dashed=u != 'u1')
                       for u in ('u1', 'u3', 'u4')))

    def column(*panels):
        return fl.SplitContainer(direction='column',
                                 items=[fl.SplitItem(content=p) for p in panels])

    return fl.Layout(
        content=fl.SplitContainer(direction='row', items=[
            fl.SplitItem(proportion=1.0, content=scene),
            fl.SplitItem(proportion=1.0, content=column(velocity, angles, depth)),
            fl.SplitItem(proportion=1.0, content=column(masses, commands))]),
        user_scripts={'glide-angle': fl.UserScript(name='glide angle',
                                                   source_code=GLIDE_ANGLE_SCRIPT)})


def exported(built: Optional[fl.Layout] = None) -> Dict[str, object]:
    """The layout in the form the Foxglove app exports and imports (see the module
    docstring)."""
    tree = json.loads((built or layout()).to_json())
    config_by_id = {}

    def node(item):
        if item['type'] == 'panel':
            kind = CLASSIC_KINDS[item['panelType']]
            key = f'{kind}!{PANEL_IDS[item["title"]]}'
            if key in config_by_id:
                raise ValueError(f'two panels named {key}')
            config_by_id[key] = dict(item.get('config') or {},
                                     **({'foxglovePanelTitle': item['title']}
                                        if item.get('title') else {}))
            return key
        if item['type'] == 'split':
            return split(item['direction'], item['items'])
        raise ValueError(f'no exported form for a {item["type"]} container')

    def split(direction, items):
        first, rest = items[0], items[1:]
        if not rest:
            return node(first['content'])
        total = sum(i['proportion'] for i in items)
        return {'first': node(first['content']), 'second': split(direction, rest),
                'direction': direction,
                'splitPercentage': round(100.0 * first['proportion'] / total, 3)}

    root = node(tree['content'])
    scripts = {key: {'name': s['name'], 'sourceCode': s['sourceCode']}
               for key, s in (tree.get('userScripts') or {}).items()}
    return {'configById': config_by_id, 'globalVariables': tree.get('variables') or {},
            'userNodes': scripts, 'playbackConfig': {'speed': 1.0}, 'layout': root}


def text() -> str:
    """The JSON text of config/foxglove_layout.json."""
    return json.dumps(exported(), indent=2) + '\n'


def main(argv=None) -> int:
    """``python -m glider_bag.layout [FILE]``; returns the exit status (2 with one line for a
    bad command line or a FILE that cannot be written)."""
    import argparse
    parser = argparse.ArgumentParser(prog='python -m glider_bag.layout',
                                     description='Write the Foxglove layout of the glider '
                                                 'topics (Layouts > Import from file...).')
    parser.add_argument('file', nargs='?', help='the JSON file to write (default: stdout)')
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    if args.file is None:
        sys.stdout.write(text())
        return 0
    try:
        with open(args.file, 'w', encoding='utf-8') as stream:
            stream.write(text())
    except OSError as exc:
        print(f'{parser.prog}: error: cannot write {args.file}: {exc.strerror}',
              file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
