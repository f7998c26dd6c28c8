"""CPU cost of the ECUs' CAN path: the transmit scheduler with encoding, and one frame's encode
and decode, for every ECU of every vehicle preset.

- ``tx``: ``CyclicTransmitter.frames`` over ``--ticks`` 20 ms ticks (release timing with the
  preset's fitted jitter, alive counters, encoding, E2E/checksums, ``CanFrame``), per tick and
  per frame; signal values change every tick. No SecOC sender (the AEB ECU's MAC is a
  separate cost, ``cryptography``'s CMAC).
- ``encode`` / ``decode``: ``VehicleNetwork.encode`` / ``decode`` per frame over every message
  the ECUs send, and the same through cantools as ``VehicleNetwork`` used it before issue 14
  (saturation loop + ``Message.encode``; ``Message.decode``), in the same process.

Thread CPU time, best of ``--repeat`` runs (on a shared machine the least disturbed run is the
closest to an idle one). Prints figures and a JSON line; asserts nothing.

    . tools/env.sh && python bench/ecu_transmit.py [--repeat 5] [--ticks 500] [--json]
    . tools/env.sh && python bench/ecu_transmit.py --tree /work/wt/s5start   (before / after)

``--tree DIR`` runs this script on another checkout's simdat_vehicle (its ros_ws/src first on
PYTHONPATH: pure Python, no build needed) in a subprocess, then on this one, side by side.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable

from simdat_vehicle.can.database import VehicleNetwork
from simdat_vehicle.can.transmitter import CyclicTransmitter
from simdat_vehicle.vehicle_params import PRESETS, load_preset, preset_ecu_timing

TICK_NS = 20_000_000


def _signals(network: VehicleNetwork, names: list[str], tick: int) -> dict[str, dict[str, float]]:
    """Every signal of the named messages at a value inside its range that changes per tick."""
    out: dict[str, dict[str, float]] = {}
    for name in names:
        message = network.database.get_message_by_name(name)
        values = {}
        for k, signal in enumerate(message.signals):
            # inside both the DBC range and what the signal's bits can hold (some real-car
            # DBCs state ranges past their width: cantools refuses those values)
            width = (1 << (signal.length - 1)) if signal.is_signed else (1 << signal.length)
            raw_low = -width if signal.is_signed else 0
            ends = sorted((signal.offset + raw_low * signal.scale,
                           signal.offset + (width - 1) * signal.scale))
            low = max(signal.minimum if signal.minimum is not None else 0.0, ends[0])
            high = min(signal.maximum if signal.maximum is not None else 100.0, ends[1])
            values[signal.name] = low + (high - low) * (((tick + 7 * k) * 37) % 100) / 100.0
        out[name] = values
    return out


def _best(work: Callable[[], object], repeat: int) -> float:
    best = math.inf
    for _ in range(repeat):
        started = time.thread_time()
        work()
        best = min(best, time.thread_time() - started)
    return best


def _cantools_encode(network: VehicleNetwork, name: str, signals: dict[str, float],
                     counter: int) -> bytes:
    """VehicleNetwork.encode's payload as it was computed before issue 14 (before E2E)."""
    spec = network.spec(name)
    message = network.database.get_message_by_name(name)
    values: dict[str, float] = {}
    for signal in message.signals:
        if signal.name == spec.counter_signal:
            values[signal.name] = counter
            continue
        value = float(signals.get(signal.name, 0.0))
        if math.isnan(value):
            value = 0.0
        low = signal.minimum if signal.minimum is not None else -math.inf
        high = signal.maximum if signal.maximum is not None else math.inf
        values[signal.name] = min(max(value, low), high)
    return bytes(message.encode(values, scaling=True, strict=False))


def measure(ticks: int, repeat: int) -> dict[str, Any]:
    """The figures of this checkout, by preset and ECU."""
    out: dict[str, Any] = {}
    for preset in sorted(PRESETS):
        vehicle = load_preset(preset)
        network = VehicleNetwork.for_vehicle(vehicle.can)
        timing = preset_ecu_timing(preset, vehicle)
        for ecu in network.transmitters:
            names = [spec.name for spec in network.specs_sent_by(ecu)]
            inputs = [_signals(network, names, tick) for tick in range(ticks)]
            tx = CyclicTransmitter(network, ecu, ecu.lower(), timing)
            count = [0]

            def run(tx: CyclicTransmitter = tx, inputs: list[Any] = inputs,
                    count: list[int] = count) -> None:
                tx.reset(42)
                count[0] = sum(len(tx.frames(t, TICK_NS, s)) for t, s in enumerate(inputs))

            tx_s = _best(run, repeat)
            frames = max(1, count[0])
            payloads = [(spec.frame_id, network.encode(spec.name, inputs[t][spec.name], t % 15))
                        for t in range(ticks) for spec in network.specs_sent_by(ecu)]
            encodes = [(name, inputs[t][name], t % 15) for t in range(ticks) for name in names]

            def fast_encode(network: VehicleNetwork = network, encodes: list[Any] = encodes
                            ) -> None:
                for name, values, counter in encodes:
                    network.encode(name, values, counter)

            def slow_encode(network: VehicleNetwork = network, encodes: list[Any] = encodes
                            ) -> None:
                for name, values, counter in encodes:
                    _cantools_encode(network, name, values, counter)

            def fast_decode(network: VehicleNetwork = network, payloads: list[Any] = payloads
                            ) -> None:
                for frame_id, data in payloads:
                    network.decode(frame_id, data)

            def slow_decode(network: VehicleNetwork = network, payloads: list[Any] = payloads
                            ) -> None:
                by_id = {m.frame_id: m for m in network.database.messages}
                for frame_id, data in payloads:
                    by_id[frame_id].decode(data, decode_choices=False, scaling=True)

            out[f'{preset}/{ecu}'] = {
                'frames_per_tick': round(frames / ticks, 2),
                'tx_us_per_tick': round(1e6 * tx_s / ticks, 2),
                'tx_us_per_frame': round(1e6 * tx_s / frames, 2),
                'encode_us': round(1e6 * _best(fast_encode, repeat) / len(encodes), 2),
                'encode_cantools_us': round(1e6 * _best(slow_encode, repeat) / len(encodes), 2),
                'decode_us': round(1e6 * _best(fast_decode, repeat) / len(payloads), 2),
                'decode_cantools_us': round(1e6 * _best(slow_decode, repeat) / len(payloads), 2),
            }
    return out


def _table(figures: dict[str, Any], label: str) -> None:
    print(f'{label}: thread CPU, best of runs (us; shared machine)')
    print(f'  {"preset/ECU":34s} frames/tick tx us/tick tx us/frame  encode (cantools)  '
          'decode (cantools)')
    for key, row in figures.items():
        print(f'  {key:34s} {row["frames_per_tick"]:11.2f} {row["tx_us_per_tick"]:10.1f} '
              f'{row["tx_us_per_frame"]:11.2f} {row["encode_us"]:7.2f} '
              f'({row["encode_cantools_us"]:6.2f})   {row["decode_us"]:6.2f} '
              f'({row["decode_cantools_us"]:6.2f})')


def _tree_figures(tree: Path, ticks: int, repeat: int) -> dict[str, Any]:
    """This script on ``tree``'s simdat_vehicle, in a subprocess."""
    env = dict(os.environ)
    src = tree.resolve() / 'ros_ws' / 'src' / 'simdat_vehicle'
    env['PYTHONPATH'] = os.pathsep.join([str(src), env.get('PYTHONPATH', '')])
    result = subprocess.run([sys.executable, __file__, '--json', '--ticks', str(ticks),
                             '--repeat', str(repeat)], env=env, check=True,
                            capture_output=True, text=True)
    return json.loads(result.stdout.strip().splitlines()[-1])['figures']


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeat', type=int, default=5, help='best of N runs (default 5)')
    parser.add_argument('--ticks', type=int, default=500, help='20 ms ticks per run')
    parser.add_argument('--tree', type=Path, action='append', default=[],
                        help='another checkout measured first (before / after)')
    parser.add_argument('--json', action='store_true', help='print one JSON line at the end')
    args = parser.parse_args()
    trees = {str(tree): _tree_figures(tree, args.ticks, args.repeat) for tree in args.tree}
    figures = measure(args.ticks, args.repeat)
    for tree, tree_figures in trees.items():
        _table(tree_figures, tree)
    _table(figures, str(Path(__file__).resolve().parents[1]))
    if args.json:
        print(json.dumps({'bench': 'ecu_transmit', 'ticks': args.ticks, 'repeat': args.repeat,
                          'figures': figures, 'trees': trees}))


if __name__ == '__main__':
    main()
