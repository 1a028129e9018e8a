"""Peer benchmark: rejax's TD3 on Brax's Ant (MJX backend), many agents in one jitted program.

    python benchmarks/rejax_td3.py --agents 1 2 --steps 2000           # CPU, tiny sizes
    python benchmarks/rejax_td3.py --agents 1 10 64 256 --steps 2000   # GPU

rejax (PyPI ``rejax==0.1.3``, needs ``gymnax==0.0.9`` and ``brax``; ``pip install -e
.[peer]``) is the closest published peer: TD3 written in JAX end to end, environment
included, so ``jax.vmap(algo.train)`` trains many agents in one program. It is set up at
the hyperparameters of our faithful recipe (``TD3Config()`` defaults):

* actor and twin critics 256-256 ReLU. ``TD3.create`` always builds 64-64 swish nets,
  so the struct's ``actor`` / ``critic`` fields are replaced after ``create``;
* batch 256, one gradient update per env step (``num_epochs = num_envs``), Adam 3e-4
  for both nets, gamma 0.99, Polyak tau 0.005 (rejax ``polyak = 1 - tau``), exploration
  noise 0.1, target policy noise 0.2 clipped to 0.5, policy delay 2, no gradient clipping;
* replay of ``--buffer`` transitions per agent (100k, as train_throughput.py's default).

How it is timed (``measure``): one program ``vmap(algo.train)`` continues training from a
batch of train states (``algo.train(train_state=ts)``) for ``steps`` env steps per agent.
The states come from ``vmap(algo.init_state)`` over PRNG keys. ``compile_s`` is init plus
the first call, compile included. rejax samples uniform random actions and does no update
until ``global_step > fill_buffer`` (set to one batch), so calls run untimed until that
warm-up is over, then ``repeats`` calls are timed: ``agent_steps_s = agents * env steps
per agent / wall`` (the fastest call). This mirrors train_throughput.py's ``init_fn`` and
``chunk``. rejax keeps ``global_step`` a scalar shared by all agents, so its
``lax.cond``s (warm-up or not, target update or not) stay real branches under vmap; the
state axes here keep it unbatched too.

What differs from our pipeline, so read the ratio as "same learner settings, different
workload", not as like for like:

* Task: Brax's Ant, one fixed body (nv 14; only the four feet collide with the floor;
  Newton 1 iteration / 4 line-search steps, Euler damping off, MuJoCo's default pyramidal
  cone; 27-dim observation, no contact forces; reward forward + healthy 1 - 0.5 ctrl
  cost; terminates when the torso leaves z in [0.2, 1]). Ours steps a padded template
  holding any genome (nv 102 and 61 contacts for the default 6 x 4 template), Newton 4/8,
  elliptic cones, contact forces in the observation, per-body action masks. One MJX step
  of ours costs several times Brax's Ant's.
* Time limits: rejax's Brax adapter returns Brax's ``done``, which includes the
  1000-step truncation, and stores it as terminal (no bootstrap). Ours bootstraps
  through truncation (``terminated = done * (1 - truncation)``).
* Replay sampling: rejax draws a batch *without* replacement (``jax.random.choice`` with
  weights, i.e. Gumbel top-k over the whole buffer, O(buffer size) per update); ours
  samples indices with replacement (O(batch)).
* Target networks: rejax does one Polyak update per ``policy_delay`` collect steps,
  whatever ``num_envs``; with E > 1 that is fewer target updates per gradient step than ours.
* Evaluation: rejax's train loop evaluates 128 full episodes every ``eval_freq`` steps.
  Here ``eval_callback`` is a no-op and the initial evaluation is skipped, so the timing
  is training only, like our ``train_chunk``.
* XLA:CPU: importing ``evojax_morph`` applies the package's CPU workarounds (lowering of
  batched Cholesky / triangular solves), so both sides run under the same settings; GPU
  programs are unaffected.
"""

from __future__ import annotations

import argparse
import time

import jax

from evojax_morph import TD3Config


def _no_eval(algo, ts, rng):
    """Stand-in for rejax's eval callback: evaluation is not part of the timed work."""
    return ()


def make_algo(num_envs: int = 1, steps: int = 2000, buffer_size: int = 100_000):
    """rejax TD3 on Brax Ant (MJX) at our faithful recipe's settings.

    One ``algo.train`` call runs ``steps`` env steps per agent, rounded up to a multiple of
    ``num_envs * policy_delay`` (rejax's train iteration), with no evaluation.
    """
    from flax import linen as nn
    from rejax import TD3
    from rejax.networks import DeterministicPolicy, QNetwork

    cfg = TD3Config(num_envs=num_envs, buffer_size=buffer_size, warmup_steps=0)
    assert cfg.actor_lr == cfg.critic_lr, "rejax has one learning rate for both nets"
    assert cfg.max_grad_norm is None, "rejax clips elementwise, not by global norm"
    algo = TD3.create(
        env="brax/ant",
        env_params={"backend": "mjx"},
        num_envs=num_envs,
        num_epochs=cfg.updates_per_vector_step,  # gradient updates per vector step
        batch_size=cfg.batch_size,
        buffer_size=cfg.buffer_size,
        fill_buffer=cfg.batch_size,  # sampling without replacement needs a full batch
        learning_rate=cfg.actor_lr,
        gamma=cfg.discount,
        polyak=1.0 - cfg.tau,
        exploration_noise=cfg.expl_noise,
        target_noise=cfg.policy_noise,
        target_noise_clip=cfg.noise_clip,
        policy_delay=cfg.policy_delay,
        total_timesteps=steps,
        eval_freq=steps,  # one (no-op) evaluation per call
        skip_initial_evaluation=True,
    )
    act = getattr(nn, cfg.activation)
    space = algo.env.action_space(algo.env_params)
    return algo.replace(
        actor=DeterministicPolicy(action_dim=space.shape[0], action_range=(space.low, space.high),
                                  hidden_layer_sizes=cfg.hidden, activation=act),
        critic=QNetwork(hidden_layer_sizes=cfg.hidden, activation=act),
        eval_callback=_no_eval,
    )


def init_states(algo, num_agents: int, seed: int = 0):
    """A batch of train states, one per agent: every array leaf has a leading axis of
    ``num_agents`` (e.g. replay obs (A, buffer, 27)) except ``global_step``, a shared scalar."""
    keys = jax.random.split(jax.random.PRNGKey(seed), num_agents)
    ts = jax.jit(jax.vmap(algo.init_state))(keys)
    return ts.replace(global_step=ts.global_step[0])


def make_train(algo, ts):
    """jit(vmap(algo.train)) over the agents of ``ts``: (states) -> states after one call."""
    axes = jax.tree.map(lambda _: 0, ts).replace(global_step=None)

    def train(state):
        return algo.train(train_state=state)[0]

    donate = (0,) if jax.default_backend() != "cpu" else ()  # the replay buffers dominate memory
    return jax.jit(jax.vmap(train, in_axes=(axes,), out_axes=axes), donate_argnums=donate)


def _timed(fn, ts):
    t = time.perf_counter()
    ts = jax.block_until_ready(fn(ts))
    return ts, time.perf_counter() - t


def measure(num_agents: int, steps: int, num_envs: int = 1, buffer_size: int = 100_000,
            repeats: int = 1, seed: int = 0) -> dict:
    """Time rejax TD3 for ``num_agents`` agents x ``num_envs`` envs, ``steps`` env steps
    per agent and call. Returns compile_s (init + first call, compile included),
    agent_steps_s (steady state: agents * env steps per agent / wall of a later call,
    the fastest of ``repeats``), agent_updates_s, seq_step_ms (one vector step of all
    agents with its updates) and steps_per_call (env steps per agent actually run)."""
    algo = make_algo(num_envs, steps, buffer_size)
    t = time.perf_counter()
    ts = init_states(algo, num_agents, seed)
    train = make_train(algo, ts)
    ts = jax.block_until_ready(train(ts))
    compile_s = time.perf_counter() - t
    while int(ts.global_step) <= algo.fill_buffer:  # warm-up: no updates yet, not timed
        ts = train(ts)
    walls = []
    for _ in range(repeats):
        start = int(ts.global_step)
        ts, wall = _timed(train, ts)
        walls.append(wall)
    env_steps = int(ts.global_step) - start  # per agent, after rejax's rounding
    wall = min(walls)
    updates_per_env_step = algo.num_epochs / num_envs
    return {
        "agents": num_agents, "envs": num_envs, "batch": algo.batch_size,
        "updates/vstep": algo.num_epochs, "steps_per_call": env_steps,
        "compile_s": compile_s, "seq_step_ms": 1e3 * wall * num_envs / env_steps,
        "agent_steps_s": num_agents * env_steps / wall,
        "agent_updates_s": num_agents * env_steps * updates_per_env_step / wall,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--agents", type=int, nargs="+", default=[1, 2])
    p.add_argument("--steps", type=int, default=2000, help="env steps per agent per timed call")
    p.add_argument("--envs", type=int, default=1, help="parallel envs per agent")
    p.add_argument("--buffer", type=int, default=100_000, help="replay size per agent")
    p.add_argument("--repeats", type=int, default=1, help="timed calls; the fastest counts")
    args = p.parse_args()

    from importlib.metadata import version

    import brax

    print(f"device: {jax.devices()[0].device_kind} | jax {jax.__version__} | rejax {version('rejax')} "
          f"| brax {brax.__version__} | mujoco-mjx {version('mujoco-mjx')}")
    rows = []
    for n in args.agents:
        rows.append(measure(n, args.steps, args.envs, args.buffer, args.repeats))
        print(rows[-1], flush=True)

    print()
    print(f"{'agents':>6} {'E':>4} {'batch':>6} {'upd/vs':>6} {'steps/call':>10} {'compile s':>10} "
          f"{'seq step ms':>12} {'agent-steps/s':>14} {'agent-upd/s':>12}")
    for r in rows:
        print(f"{r['agents']:6d} {r['envs']:4d} {r['batch']:6d} {r['updates/vstep']:6d} "
              f"{r['steps_per_call']:10d} {r['compile_s']:10.1f} {r['seq_step_ms']:12.2f} "
              f"{r['agent_steps_s']:14.0f} {r['agent_updates_s']:12.0f}")


if __name__ == "__main__":
    main()
