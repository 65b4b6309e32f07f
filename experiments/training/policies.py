"""The asymmetric actor-critic policy of training with ``privileged=True``: the critic sees the
disturbance force f_d that ``WaypointQuadSB3VecEnv(privileged=True)`` appends to each
observation; the actor never does (Assumption 1 of the paper)."""

from __future__ import annotations

from typing import Any

from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import MlpExtractor

from wpmpc_gym.sb3 import PRIVILEGED_DIM


class _ActorWithoutPrivileged(MlpExtractor):
    """SB3's MlpExtractor whose policy network reads the features minus their last
    ``privileged_dim`` entries; the value network reads them all."""

    def __init__(self, feature_dim: int, net_arch: Any, activation_fn: Any, device: Any,
                 privileged_dim: int):
        super().__init__(feature_dim, net_arch, activation_fn, device)
        if not 0 < privileged_dim < feature_dim:
            raise ValueError(f"privileged_dim must be in 1..{feature_dim - 1}, got {privileged_dim}")
        self.privileged_dim = privileged_dim
        self.policy_net = MlpExtractor(feature_dim - privileged_dim, net_arch, activation_fn, device).policy_net

    def forward_actor(self, features: Any) -> Any:
        return self.policy_net(features[..., : -self.privileged_dim])

    def forward(self, features: Any) -> tuple[Any, Any]:
        return self.forward_actor(features), self.forward_critic(features)


class PrivilegedCriticPolicy(ActorCriticPolicy):
    """An asymmetric actor-critic: SB3's MLP actor-critic on an observation whose last
    ``privileged_dim`` entries (f_d, from ``WaypointQuadSB3VecEnv(privileged=True)``) only the
    value network reads. Deterministic and stochastic actions do not depend on those entries
    (tests/test_ppo.py), so a trained policy flies an env without them, given any filler."""

    def __init__(self, *args: Any, privileged_dim: int = PRIVILEGED_DIM, **kwargs: Any):
        self.privileged_dim = int(privileged_dim)  # read by _build_mlp_extractor during __init__
        super().__init__(*args, **kwargs)

    def _build_mlp_extractor(self) -> None:
        self.mlp_extractor = _ActorWithoutPrivileged(self.features_dim, self.net_arch, self.activation_fn,
                                                     self.device, self.privileged_dim)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return {**super()._get_constructor_parameters(), "privileged_dim": self.privileged_dim}
