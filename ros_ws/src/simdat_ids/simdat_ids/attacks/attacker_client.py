"""The attacker ECU as a lockstep client: the scenario's `attacks:` through attacks.catalogue.

Its frames compete in arbitration like any ECU's; ``AttackState`` is ground truth (labels for
the evaluation), never read by the IDS. Tick-based and seeded from the run seed only.
"""

from __future__ import annotations

from dataclasses import dataclass

from simdat_ids.attacks.catalogue import ATTACK_TYPES, Attacker, parse_attacks
from simdat_vehicle.can.database import VehicleNetwork
from simdat_vehicle.protocol.step import StepRequest, StepResult, component_rng
from simdat_vehicle.scenario.config import ScenarioConfig
from simdat_vehicle.vehicle_params import DEFAULT_PRESET, load_preset

# Mirrors of simdat_msgs/msg/AttackState.msg: ATTACK_<TYPE> = ATTACK_TYPES.index(type) + 1.
ATTACK_NONE = 0
ATTACK_CODES = {kind: k + 1 for k, kind in enumerate(ATTACK_TYPES)}
ATTACK_NAMES = {code: kind for kind, code in ATTACK_CODES.items()} | {ATTACK_NONE: 'none'}


def vehicle_network(scenario: ScenarioConfig | None) -> VehicleNetwork:
    """The bus the attacker joins: the scenario's vehicle preset's DBC (its spoofs target that
    DBC's messages)."""
    preset = scenario.vehicle if scenario is not None else DEFAULT_PRESET
    return VehicleNetwork.for_vehicle(load_preset(preset).can)


@dataclass(frozen=True, slots=True)
class AttackState:
    """Attacker ECU state of one tick (ground truth): the active attack, frames sent, the ECU it
    silences."""
    tick: int
    attack: int = ATTACK_NONE  # ATTACK_* of the first active attack (config order)
    active: bool = False
    frames_injected: int = 0
    suspended_ecu: str = ''  # client whose frames the bus drops in this tick


class AttackerClient:
    """The attacker ECU as a lockstep client: the scenario's attacks on the run seed's stream."""
    name = 'attacker'

    def __init__(self, scenario: ScenarioConfig | None = None,
                 network: VehicleNetwork | None = None) -> None:
        self._network = network or vehicle_network(scenario)
        self._specs = parse_attacks(scenario.attacks if scenario is not None else (),
                                    scenario.source if scenario is not None else '<memory>',
                                    self._network)
        self.reset(0)

    def reset(self, seed: int) -> None:
        """Start a run: a fresh attacker and its random stream from the run seed."""
        self._attacker = Attacker(self._specs, self._network)
        self._rng = component_rng(seed, self.name)

    def step(self, request: StepRequest) -> StepResult[AttackState]:
        """One tick: the attack frames queued for tick k and the state that labels them."""
        out = self._attacker.step(request.tick, request.tick_period_ns, request.rx_frames,
                                  self._rng)
        active = [spec for spec in self._specs if spec.active(request.tick)]
        attack = ATTACK_CODES[active[0].type] if active else ATTACK_NONE
        state = AttackState(request.tick, attack, bool(active), len(out.frames),
                            out.suspended_ecu or '')
        return StepResult(out.frames, state)
