"""TD3 for one body in pure JAX; a population is ``jax.vmap`` over a leading body axis.

Modules: ``config`` (TD3Config), ``networks`` (actor, twin critic, agent state),
``replay`` (device ring buffer, memory checks), ``losses`` (critic/actor losses),
``train`` (init / train_chunk / evaluate / fitness / make_population_train).
"""

from .config import TD3Config
from .networks import AgentState, Networks, init_agent, make_networks
from .replay import (ReplayBuffer, Transition, bytes_per_transition, check_memory,
                     init_buffer)
from .losses import actor_loss, critic_loss, target_action, td_target
from .train import (EvalHistory, PopulationTrain, TrainState, evaluate, fitness, init,
                    make_population_train, state_axes, train_chunk)

__all__ = [
    "TD3Config", "AgentState", "Networks", "init_agent", "make_networks", "ReplayBuffer",
    "Transition", "bytes_per_transition", "check_memory", "init_buffer", "actor_loss",
    "critic_loss", "target_action", "td_target", "EvalHistory", "PopulationTrain",
    "TrainState", "evaluate", "fitness", "init", "make_population_train", "state_axes",
    "train_chunk",
]
