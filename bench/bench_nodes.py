"""Benchmark of the three nodes as separate processes over Cyclone DDS on loopback.

* Lockstep: real-time factor (simulated time / wall time, from the plant's first command to
  its last tick) of each paper scenario with plant and controller at 1 kHz, as the plant
  reports it when it finishes.
* Realtime (wall-clock timers, latest message wins) at 500 Hz and 1 kHz (plant integration,
  joint states and control at the same rate): control latency from the plant's
  ``joint_states`` stamp to the plant receiving the command that answers it (median, p99,
  max), and the share of missed control periods (a state not answered before the plant's next
  one), measured by the plant itself in 10 us bins and read from its per-second diagnostics
  windows. Windows until the controller has had control for one full window (start-up,
  first-step compilation) are left out. CPU: share of one core used by each process over the
  measured windows. Variants: trigger ``timer``; trigger ``joint_states``; the same with the
  controller pinned to the last CPU and the plant to the first (``timing.cpu``); and that with
  the controller busy-waiting (``timing.busy_wait``). Lockstep runs blocking, pinned, and
  pinned with the controller busy-waiting.
* Composed (``collidability_system``: tracker, controller and plant in one process on one
  executor, the controller answering each state on arrival), realtime at 1 kHz, blocking and
  with the process busy-waiting: the same measures, beside the separate processes' cases.
  ``timer_skipped_share``: periods the plant's timer skipped (rcl timers skip, not replay, a
  late period), from the windows' wall time; such a period is no missed period by the plant's
  count, so it is reported beside it.
* Transport floor (:mod:`dds_pingpong`): the round trip of plain Cyclone DDS between two
  processes with no work at all, at the same rates: what no node pair can beat here. The
  realtime rows give their p99 and missed share as multiples of the blocking floor's p99 and
  share of round trips over one period at the same rate.

Run::

    python bench/bench_nodes.py [--seconds 10] [--cases all|composed]

``--cases composed``: lockstep separate and composed, the floor at 1 kHz and the realtime
1 kHz cases (trigger ``joint_states``) of both paper files, separate (blocking, pinned with the
controller busy) and composed (blocking, busy, blocking with ``--intra-process``), in one run.

``--cases targets``: the performance targets of the composition issue side by side in one run:
the blocking floor at 250 Hz, 500 Hz and 1 kHz; separate processes (trigger ``joint_states``,
blocking) at 250 Hz and 500 Hz and composed at 1 kHz (blocking, busy), both paper files; and
each file's controller step as the nodes live it (in this process, closed loop, one control
period of sleep before each step). The targets table judges: composed 1 kHz p99 <= 1 ms and
missed < 0.1 %; separate missed <= 2x the floor's share of round trips over one period and
p99 <= 1.5x (floor p99 + controller step), each at the same rate.

Writes ``bench/results_nodes.json`` and prints a table. Not a test: no pass/fail.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
from pathlib import Path
import platform
import re
import signal
import subprocess
import sys
import time

import dds_pingpong
import numpy as np
import pinocchio as pin

from collidability_ros.nodes.timing import LatencyStats
from collidability_ros.runtime import Node, rclpy
from collidability_ros.runtime.dds.discovery import loopback_environment
from collidability_ros.runtime.msgs import DiagnosticArray

HERE = Path(__file__).resolve().parent
CONFIG = HERE.parent / 'config'
NODES = ('obstacle_tracker', 'redundancy_controller', 'simulated_plant')
#: The node that busy-waits in the busy cases (both nodes busy-waiting starve a 2-core machine).
BUSY = ('redundancy_controller',)
#: (trigger, busy-waiting nodes, pinned) of the realtime runs.
REALTIME_VARIANTS = (
    ('timer', (), False),
    ('joint_states', (), False),
    ('joint_states', (), True),
    ('joint_states', BUSY, True),
)
#: (busy-waiting nodes, pinned, intra-process) of the composed realtime runs (busy: the whole
#: process; intra-process: message objects handed over, ``collidability_system --intra-process``).
COMPOSED_VARIANTS = (((), False, False), (BUSY, False, False), ((), False, True))
SYSTEM = 'collidability_system'
_CPUS = sorted(os.sched_getaffinity(0))
#: CPUs of the pinned cases: controller and plant apart (as ``scripts/run_nodes.sh --pin``).
PINS = {'redundancy_controller': _CPUS[-1], 'simulated_plant': _CPUS[0]}
_domains = itertools.count((os.getpid() % 50) * 3 + 60)
_TICKS = os.sysconf('SC_CLK_TCK')


def _command(name: str) -> list[str]:
    script = Path(sys.executable).with_name(name)
    if script.is_file():
        return [str(script)]
    module = 'system' if name == SYSTEM else name
    return [sys.executable, '-m', f'collidability_ros.nodes.{module}']


def _start(name: str, domain: int, log: Path, *ros_args: str) -> subprocess.Popen:
    env = loopback_environment(domain)  # ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, on lo
    out = log.open('w')
    return subprocess.Popen(
        _command(name) + ['--ros-args', *ros_args], env=env, stdout=out, stderr=subprocess.STDOUT
    )


def _cpu_s(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / _TICKS


def _stop(procs: dict[str, subprocess.Popen]) -> dict[str, int]:
    codes = {}
    for name, proc in procs.items():
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        try:
            codes[name] = proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            codes[name] = proc.wait()
    return codes


def _args(
    config: Path,
    node: str,
    mode: str,
    rate_hz: float | None,
    trigger: str = 'timer',
    busy: tuple[str, ...] = (),
    pin: bool = False,
) -> list[str]:
    args = ['--params-file', str(config)]
    if node != 'obstacle_tracker':
        args += ['-p', f'timing.mode:={mode}']
        args += ['-p', f'timing.busy_wait:={str(node in busy).lower()}']
        if pin:
            args += ['-p', f'timing.cpu:={PINS[node]}']
    if node == 'redundancy_controller':
        args += ['-p', f'timing.trigger:={trigger}']
    if mode == 'lockstep' and node != 'simulated_plant':
        args += ['-p', 'use_sim_time:=true']
    if rate_hz is not None and node == 'redundancy_controller':
        args += ['-p', f'control_rate_hz:={rate_hz}']
    if rate_hz is not None and node == 'simulated_plant':
        args += ['-p', f'rate_hz:={rate_hz}', '-p', f'joint_state_rate_hz:={rate_hz}']
        args += ['-p', 'duration_s:=0.0']  # the benchmark decides when to stop
    return args


def _composed_args(config: Path, node_args: dict[str, list[str]]) -> list[str]:
    """One process's ROS arguments: the file once, each node's ``-p`` prefixed with its name."""
    args = ['--params-file', str(config)]
    for node, rules in node_args.items():
        pairs = rules[2:]  # past the node's own --params-file FILE
        for flag, rule in zip(pairs[::2], pairs[1::2], strict=True):
            args += [flag, f'{node}:{rule}']
    return args + ['--', *node_args]


def lockstep(
    config: Path,
    logs: Path,
    busy: tuple[str, ...] = (),
    pin: bool = False,
    composed: bool = False,
) -> dict:
    """One full lockstep run of a paper file; the plant's real-time factor."""
    domain = next(_domains)
    tag = f'lockstep_{config.stem}_{_variant(busy, pin)}'
    node_args = {n: _args(config, n, 'lockstep', None, busy=busy, pin=pin) for n in NODES}
    if composed:
        tag, plant = f'{tag}_composed', SYSTEM
        plant_log = logs / f'{tag}.log'
        procs = {SYSTEM: _start(SYSTEM, domain, plant_log, *_composed_args(config, node_args))}
    else:
        plant = 'simulated_plant'
        procs = {n: _start(n, domain, logs / f'{tag}_{n}.log', *a) for n, a in node_args.items()}
        plant_log = logs / f'{tag}_simulated_plant.log'
    start = time.monotonic()
    try:
        procs[plant].wait(timeout=600)
    finally:
        codes = _stop(procs)
    wall_s = time.monotonic() - start
    text = plant_log.read_text()
    found = re.search(r'finished: (\d+) ticks, ([\d.]+) s simulated in ([\d.]+) s wall', text)
    if found is None:
        raise RuntimeError(f'the plant did not finish: {text[-2000:]}')
    ticks, sim_s, loop_s = int(found[1]), float(found[2]), float(found[3])
    return {
        'scenario': config.stem,
        'composed': composed,
        'busy_wait': list(busy),
        'pinned': pin,
        'rate_hz': 1000.0,
        'ticks': ticks,
        'simulated_s': sim_s,
        'wall_s': loop_s,
        'real_time_factor': sim_s / loop_s,
        'tick_wall_us': loop_s / ticks * 1e6,
        'process_wall_s': wall_s,
        'exit_codes': codes,
    }


def _values(msg: DiagnosticArray) -> dict[str, str] | None:
    for status in msg.status:
        if status.name.endswith(': plant'):
            return {kv.key: kv.value for kv in status.values}
    return None


def _variant(busy: tuple[str, ...], pin: bool) -> str:
    """``'blocking'``, ``'pinned'``, ``'pinned_controller_busy'``...: for file names, tables."""
    short = {'redundancy_controller': 'controller', 'simulated_plant': 'plant'}
    parts = ['pinned'] if pin else []
    if busy:
        parts.append('+'.join(short[n] for n in busy) + '_busy')
    return '_'.join(parts) or 'blocking'


def realtime(
    config: Path,
    rate_hz: float,
    seconds: float,
    logs: Path,
    trigger: str = 'timer',
    busy: tuple[str, ...] = (),
    pin: bool = False,
    composed: bool = False,
    intra: bool = False,
) -> dict:
    """Realtime run at ``rate_hz``; latency and missed periods from the plant's windows."""
    domain = next(_domains)
    rclpy.init(args=['bench'], domain_id=domain)
    node = Node('bench_observer')
    windows: list[tuple[dict, dict[str, float], float]] = []
    procs: dict[str, subprocess.Popen] = {}

    def on_diag(msg: DiagnosticArray) -> None:
        values = _values(msg)
        if values is not None:
            cpu = {n: _cpu_s(p.pid) for n, p in procs.items() if p.poll() is None}
            windows.append((values, cpu, time.monotonic()))

    node.create_subscription(DiagnosticArray, 'diagnostics', on_diag, 100)
    tag = f'realtime_{config.stem}_{int(rate_hz)}_{trigger}_{_variant(busy, pin)}'
    node_args = {n: _args(config, n, 'realtime', rate_hz, trigger, busy, pin) for n in NODES}
    if composed:
        tag = f'{tag}_composed' + ('_intra' if intra else '')
        args = _composed_args(config, node_args) + (['--intra-process'] if intra else [])
        procs[SYSTEM] = _start(SYSTEM, domain, logs / f'{tag}.log', *args)
    else:
        for n, args in node_args.items():
            procs[n] = _start(n, domain, logs / f'{tag}_{n}.log', *args)
    try:
        deadline = time.monotonic() + seconds + 60.0
        warm = None
        while time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
            if warm is None:
                ok = [
                    i
                    for i, (v, _, _) in enumerate(windows)
                    if int(v['window_watchdog_ticks']) == 0 and v['window_latency_histogram_10us']
                ]
                if ok:
                    warm = ok[0]  # the first full window with the controller in charge
            elif len(windows) - warm - 1 >= seconds:
                break
    finally:
        codes = _stop(procs)
        node.destroy_node()
        rclpy.try_shutdown()
    if warm is None:
        raise RuntimeError(
            f'the controller never took over ({len(windows)} diagnostics windows, none without '
            f'watchdog ticks and with latencies); logs in {logs}'
        )
    measured = windows[warm + 1 :]
    latency = LatencyStats()  # the plant's windows merged into one histogram
    ticks = missed = watchdog = 0
    max_us = 0.0
    for values, _, _ in measured:
        ticks += int(values['window_ticks'])
        missed += int(values['window_missed_periods'])
        watchdog += int(values['window_watchdog_ticks'])
        max_us = max(max_us, float(values['window_latency_max_us']))
        for pair in values['window_latency_histogram_10us'].split():
            i, c = pair.split(':')
            latency.counts[int(i)] += int(c)

    (_, first_cpu, first_s), (_, last_cpu, last_s) = windows[warm], measured[-1]
    span_s = last_s - first_s  # wall time of the measured windows (each ~1000 ticks)
    cpu = {n: (last_cpu[n] - first_cpu[n]) / span_s for n in first_cpu if n in last_cpu}
    skipped = max(0.0, 1.0 - ticks / (span_s * rate_hz)) if span_s > 0 else np.nan
    return {
        'scenario': config.stem,
        'composed': composed,
        'intra_process': intra,
        'trigger': trigger,
        'busy_wait': list(busy),
        'pinned': pin,
        'rate_hz': rate_hz,
        'measured_s': span_s,
        'ticks': ticks,
        'commands_timed': latency.count,
        'latency_p50_us': latency.percentile_us(50.0),
        'latency_p99_us': latency.percentile_us(99.0),
        'latency_max_us': max_us,
        'missed_periods': missed,
        'missed_share': missed / ticks if ticks else np.nan,
        'timer_skipped_share': skipped,
        'watchdog_ticks': watchdog,
        'cpu_core_share': cpu,
        'exit_codes': codes,
    }


def _table(results: dict) -> str:
    lines = [
        '| transport floor (pong) | rate [Hz] | round trip p50 / p99 / p99.9 / max [us] '
        '| round trips > 1 period |',
        '|---|---|---|---|',
    ]
    for r in results['transport_floor']:
        lines.append(
            f'| plain Cyclone DDS ({r["pong"]}) | {r["rate_hz"]:g} | {r["rtt_p50_us"]:.0f} / '
            f'{r["rtt_p99_us"]:.0f} / {r["rtt_p999_us"]:.0f} / {r["rtt_max_us"]:.0f} '
            f'| {100 * r["over_one_period_share"]:.2f} % |'
        )
    lines += [
        '',
        '| mode (trigger, waiting) | scenario | rate [Hz] | real-time factor '
        '| latency p50 / p99 / max [us] '
        '| missed periods | p99 / floor p99, missed / floor over-period '
        '| timer-skipped periods | CPU (controller, plant; or process) |',
        '|---|---|---|---|---|---|---|---|---|',
    ]
    floors = {r['rate_hz']: r for r in results['transport_floor'] if r['pong'] == 'blocking'}
    for r in results['lockstep']:
        lines.append(
            f'| lockstep {"composed" if r.get("composed") else "separate"} '
            f'({_variant(tuple(r["busy_wait"]), r["pinned"])}) | {r["scenario"]} '
            f'| {r["rate_hz"]:g} | {r["real_time_factor"]:.2f} '
            f'({r["tick_wall_us"]:.0f} us/tick) | - | - | - | - | - |'
        )
    for r in results['realtime']:
        cpu = r['cpu_core_share']
        floor = floors.get(r['rate_hz'])
        ratios = '-'
        if floor is not None:
            over = floor['over_one_period_share']
            missed_x = r['missed_share'] / over if over > 0 else np.inf
            ratios = f'{r["latency_p99_us"] / floor["rtt_p99_us"]:.2f}x, {missed_x:.2f}x'
        composed = r.get('composed', False)
        where = 'composed' if composed else 'separate'
        if r.get('intra_process'):
            where += ' intra-process'
        cpus = (
            f'{cpu.get(SYSTEM, np.nan):.2f}'
            if composed
            else f'{cpu.get("redundancy_controller", np.nan):.2f}, '
            f'{cpu.get("simulated_plant", np.nan):.2f}'
        )
        lines.append(
            f'| realtime {where} ({r["trigger"]}, '
            f'{_variant(tuple(r["busy_wait"]), r["pinned"])}) '
            f'| {r["scenario"]} '
            f'| {r["rate_hz"]:g} | 1.00 (wall) | '
            f'{r["latency_p50_us"]:.0f} / {r["latency_p99_us"]:.0f} / {r["latency_max_us"]:.0f} '
            f'| {100 * r["missed_share"]:.2f} % ({r["missed_periods"]} of {r["ticks"]}) '
            f'| {ratios} | {100 * r.get("timer_skipped_share", np.nan):.2f} % | {cpus} |'
        )
    return '\n'.join(lines)


def _composed_cases(args, kinematic: Path, dynamic: Path) -> dict:
    """``--cases composed``: floor and realtime 1 kHz cases, separate and composed, one run."""
    separate = (((), False, False), (BUSY, True, False))
    return {
        'transport_floor': [
            dds_pingpong.measure(next(_domains), 1000.0, pong, args.seconds)
            for pong in ('blocking', 'busy')
        ],
        'lockstep': [
            lockstep(path, args.logs, composed=composed)
            for path in (kinematic, dynamic)
            for composed in (False, True)
        ],
        'realtime': [
            realtime(
                path, 1000.0, args.seconds, args.logs, 'joint_states', busy, pin, composed, intra
            )
            for path in (kinematic, dynamic)
            for composed, variants in ((False, separate), (True, COMPOSED_VARIANTS))
            for busy, pin, intra in variants
        ],
    }


def controller_step(config: Path, rate_hz: float, steps: int = 2000) -> dict:
    """Median and p90 of the controller step of ``config`` [us], each after one period of sleep.

    The closed loop of the simulator (the file's scene and plant); the sleep leaves the caches as
    a node finds them when its next state arrives.
    """
    from collidability_ros.core.config.scenario import load_scenario
    from collidability_ros.core.control.controller import RedundancyController

    s = load_scenario(config)
    robot, cfg = s.controller.robot, s.controller.controller
    controller = RedundancyController(robot, cfg)
    data = robot.create_data()
    period_s, dt = 1.0 / rate_hz, cfg.control_period_s
    q, v = np.array(s.plant.q0, dtype=float), np.zeros(robot.nv)
    samples = np.empty(steps)
    for k in range(steps + 50):  # 50 untimed steps: first-use compilation
        if k % 1000 == 0:
            q, v = np.array(s.plant.q0, dtype=float), np.zeros(robot.nv)
            controller.reset()
        time.sleep(period_s)
        t0 = time.perf_counter_ns()
        out = controller.step((k % 1000) * dt, q, v, s.tracker.scripted)
        if k >= 50:
            samples[k - 50] = (time.perf_counter_ns() - t0) * 1e-3
        if cfg.law == 'dynamic':
            v = v + dt * pin.aba(robot.model, data, q, v, out.command)
        else:
            v = out.command
        q = pin.integrate(robot.model, q, v * dt)
    return {
        'scenario': config.stem,
        'rate_hz': rate_hz,
        'median_us': float(np.median(samples)),
        'p90_us': float(np.percentile(samples, 90)),
        'n': steps,
    }


def _targets_cases(args, kinematic: Path, dynamic: Path) -> dict:
    """``--cases targets``: floors, separate 250/500 Hz, composed 1 kHz, controller steps."""
    rates = (250.0, 500.0, 1000.0)
    files = (kinematic, dynamic)
    return {
        'transport_floor': [
            dds_pingpong.measure(next(_domains), rate, 'blocking', args.seconds) for rate in rates
        ],
        'lockstep': [],
        'realtime': [
            realtime(path, rate, args.seconds, args.logs, 'joint_states')
            for path in files
            for rate in (250.0, 500.0)
        ]
        + [
            realtime(path, 1000.0, args.seconds, args.logs, 'joint_states', busy, False, True)
            for path in files
            for busy in ((), BUSY)
        ],
        'controller_step': [controller_step(path, rate) for path in files for rate in rates],
    }


def _targets_table(results: dict) -> str:
    """Each realtime row against its target of the composition issue, ratios first."""
    floors = {r['rate_hz']: r for r in results['transport_floor'] if r['pong'] == 'blocking'}
    steps = {(r['scenario'], r['rate_hz']): r for r in results.get('controller_step', [])}
    lines = [
        '| case | scenario | rate [Hz] | missed / target | p99 / target | met |',
        '|---|---|---|---|---|---|',
    ]
    for r in results['realtime']:
        rate, composed = r['rate_hz'], r.get('composed', False)
        if composed and rate == 1000.0:
            missed_target, p99_target = 0.001, 1000.0
        elif not composed and rate in (250.0, 500.0) and rate in floors:
            step = steps.get((r['scenario'], rate))
            if step is None:
                continue
            missed_target = 2.0 * floors[rate]['over_one_period_share']
            p99_target = 1.5 * (floors[rate]['rtt_p99_us'] + step['median_us'])
        else:
            continue
        missed_x = r['missed_share'] / missed_target if missed_target > 0 else np.inf
        if missed_target == 0 and r['missed_share'] == 0:
            missed_x = 0.0
        p99_x = r['latency_p99_us'] / p99_target
        where = 'composed' if composed else 'separate'
        lines.append(
            f'| {where} ({_variant(tuple(r["busy_wait"]), r["pinned"])}) | {r["scenario"]} '
            f'| {rate:g} | {missed_x:.2f}x ({100 * r["missed_share"]:.3f} % of '
            f'{100 * missed_target:.3f} %) | {p99_x:.2f}x ({r["latency_p99_us"]:.0f} of '
            f'{p99_target:.0f} us) | {"yes" if missed_x <= 1.0 and p99_x <= 1.0 else "no"} |'
        )
    for r in results.get('controller_step', []):
        lines.append(
            f'| controller step after one period of sleep | {r["scenario"]} | '
            f'{r["rate_hz"]:g} | - | median {r["median_us"]:.0f} us, p90 {r["p90_us"]:.0f} us '
            '(this machine) | - |'
        )
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark, write the JSON file, print the table."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seconds', type=float, default=10.0, help='measured realtime [s]')
    parser.add_argument(
        '--out',
        type=Path,
        help='results file (default: results_nodes.json, with --cases '
        'targets results_nodes_targets.json, with --cases composed results_nodes_composed.json)',
    )
    parser.add_argument('--logs', type=Path, default=HERE / '_work' / 'nodes')
    parser.add_argument(
        '--cases',
        choices=('all', 'composed', 'targets'),
        default='all',
        help='see the module docstring',
    )
    args = parser.parse_args(argv)
    if args.out is None:
        suffix = '' if args.cases == 'all' else f'_{args.cases}'
        args.out = HERE / f'results_nodes{suffix}.json'
    args.logs.mkdir(parents=True, exist_ok=True)
    # The observer of this process discovers the nodes as they discover each other (on lo).
    os.environ.update(loopback_environment())
    kinematic, dynamic = CONFIG / 'paper_kinematic.yaml', CONFIG / 'paper_dynamic.yaml'
    results = {
        'machine': {
            'python': platform.python_version(),
            'cpus': os.cpu_count(),
            'runtime': 'dds',
            'load_average_at_start': os.getloadavg(),
        },
    }
    if args.cases == 'composed':
        results.update(_composed_cases(args, kinematic, dynamic))
    elif args.cases == 'targets':
        results.update(_targets_cases(args, kinematic, dynamic))
    else:
        results['transport_floor'] = [
            dds_pingpong.measure(next(_domains), rate, pong, args.seconds)
            for rate in (500.0, 1000.0)
            for pong in ('blocking', 'busy')
        ]
        results['lockstep'] = [
            lockstep(path, args.logs, busy, pin)
            for busy, pin in (((), False), ((), True), (BUSY, True))
            for path in (kinematic, dynamic)
        ] + [lockstep(path, args.logs, composed=True) for path in (kinematic, dynamic)]
        results['realtime'] = [
            realtime(path, rate, args.seconds, args.logs, trigger, busy, pin)
            for trigger, busy, pin in REALTIME_VARIANTS
            for path, rate in ((kinematic, 500.0), (kinematic, 1000.0), (dynamic, 1000.0))
        ] + [
            realtime(path, 1000.0, args.seconds, args.logs, 'joint_states', busy, pin, True, intra)
            for busy, pin, intra in COMPOSED_VARIANTS
            for path in (kinematic, dynamic)
        ]
    results['machine']['load_average_at_end'] = os.getloadavg()
    args.out.write_text(json.dumps(results, indent=2) + '\n')
    print(_table(results))
    if args.cases == 'targets':
        print('\n' + _targets_table(results))
    print(f'\n(written to {args.out}; node logs in {args.logs})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
