"""The attacker ECU as a lockstep client: the scenario's `attacks:` through simdat_ids.attacks."""

from __future__ import annotations

from dataclasses import dataclass

from simdat_ids.attacks import ATTACK_TYPES, Attacker, parse_attacks
from simdat_vehicle.scenario import ScenarioConfig
from simdat_vehicle.step import StepRequest, StepResult, component_rng

ATTACK_NONE = 0


@dataclass(frozen=True, slots=True)
class AttackState:
    tick: int
    attack: int
    active: bool
    frames_injected: int
    suspended_ecu: str = ''


class AttackerClient:
    name = 'attacker'

    def __init__(self, scenario: ScenarioConfig | None = None) -> None:
        self._specs = parse_attacks(scenario.attacks if scenario is not None else ())
        self.reset(0)

    def reset(self, seed: int) -> None:
        self._attacker = Attacker(self._specs)
        self._rng = component_rng(seed, self.name)

    def step(self, request: StepRequest) -> StepResult[AttackState]:
        out = self._attacker.step(request.tick, request.tick_period_ns, request.rx_frames,
                                  self._rng)
        active = [spec for spec in self._specs if spec.active(request.tick)]
        attack = ATTACK_TYPES.index(active[0].type) + 1 if active else ATTACK_NONE
        state = AttackState(request.tick, attack, bool(active), len(out.frames),
                            out.suspended_ecu or '')
        return StepResult(out.frames, state)
