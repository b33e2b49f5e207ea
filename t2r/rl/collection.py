"""Where PPO's batches come from: collected in line, or one batch ahead in a second thread.

:class:`BatchSource` hands the trainer one batch per iteration. In line (``ppo.async_collection``
off) it steps the torchrl :class:`~torchrl.collectors.Collector` when asked, with the learner's
own actor. One batch ahead (on) it collects the next batch in a worker thread while the learner
updates on the current one, as Sample Factory's and IMPALA's learners do: the physics
(``mujoco.rollout`` releases the GIL) and the update's torch kernels then run on two cores at
once. The price is a policy lag of one update: the batch an update trains on was collected with
the weights from before the previous update; PPO's ratio against the stored log-probabilities
corrects for that, and the clip bounds it.

The collection thread acts through a :class:`GeneratorPolicy`, a copy of the actor that samples
with a ``torch.Generator`` of its own. The update keeps torch's global generator (its minibatch
order, the loss's entropy samples) to itself, so a seed still gives bitwise the same run however
the two threads interleave. Every batch is collected one batch ahead, at every iteration (the
last included), so the lag does not depend on when a run evaluates, checkpoints, is interrupted or
is continued. The trainer copies the learner's weights into the collection copy only when it starts
a batch (:meth:`BatchSource.prefetch`); it evaluates only after the batch in flight is in
(:meth:`BatchSource.settle`), and a checkpoint holds the batch collected ahead and the env after it,
so a resumed or continued run equals the uninterrupted one.

A gSDE actor (``ppo.exploration: gsde``, :class:`~t2r.rl.networks.StateDependentScale`) is collected
through the copy in line too: the copy holds the noise matrix of each env, drawn anew from its
generator at the start of every batch (:meth:`GeneratorPolicy.renew_noise`), as Stable-Baselines3's
PPO does with gSDE by default. A batch boundary is where checkpoints are taken, so the matrix need not
be saved: the generator's state is.
"""

from __future__ import annotations

import copy
import math
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import InteractionType, TensorDictModuleBase, set_interaction_type
from torchrl.collectors import Collector
from torchrl.envs import EnvBase

from t2r.rl.networks import state_dependent_body


class GeneratorPolicy(TensorDictModuleBase):
    """A copy of a TanhNormal ``ProbabilisticActor`` that always samples, from its own generator.

    It writes what the actor writes in exploration mode — ``loc``, ``scale``, ``action`` and the
    actor's log-probability key — with the action drawn as the actor's distribution draws it
    (a reparameterised Normal sample pushed through the distribution's transforms) but with noise
    from ``self.generator`` instead of torch's global one. For a gSDE actor the pre-tanh noise is
    ``(σ ∘ E) f(s)`` with one matrix ``E`` per env, held until :meth:`renew_noise`; at each step its
    marginal is the actor's Normal.
    """

    def __init__(self, actor: TensorDictModuleBase, seed: int) -> None:
        super().__init__()
        self.actor = copy.deepcopy(actor)
        self.log_prob_key = actor.log_prob_key
        self.in_keys = list(actor.in_keys)
        self.out_keys = list(actor.out_keys)
        self.generator = torch.Generator().manual_seed(int(seed))
        self.gsde = state_dependent_body(self.actor)
        self._eps: torch.Tensor | None = None  # gSDE: the noise matrix of each env, (…, act_dim, feat_dim)

    def renew_noise(self) -> None:
        """gSDE: draw new noise matrices at the next step (a no-op for a state-independent actor)."""
        self._eps = None

    def load_from(self, actor: TensorDictModuleBase) -> None:
        """Copy ``actor``'s weights and buffers (the observation normaliser's included)."""
        self.actor.load_state_dict(actor.state_dict())

    @torch.no_grad()
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Write ``loc``, ``scale``, a sampled ``action`` and its log-probability into ``tensordict``."""
        dist = self.actor.get_dist(tensordict)  # writes loc and scale
        base = dist.base_dist  # (an Independent) Normal of loc and scale
        loc, scale = base.mean, base.stddev
        if self.gsde is not None:
            features = self.gsde.features(tensordict.get(self.in_keys[0]))
            shape = (*features.shape[:-1], *self.gsde.scale.log_sigma.shape)
            if self._eps is None or tuple(self._eps.shape) != shape:
                self._eps = torch.randn(shape, generator=self.generator, dtype=loc.dtype).to(loc.device)
            action = loc + self.gsde.scale.noise(features, self._eps)
        else:
            noise = torch.randn(loc.shape, generator=self.generator, dtype=loc.dtype)  # drawn on the CPU
            action = loc + scale * noise.to(loc.device)
        for transform in dist.transforms:
            action = transform(action)
        tensordict.set("action", action)
        tensordict.set(self.log_prob_key, dist.log_prob(action))
        return tensordict


class BatchSource:
    """One batch per PPO iteration from ``env``: collected in line, or one batch ahead (``ahead``).

    Args:
        env: the training env.
        actor: the learner's actor (a TanhNormal ``ProbabilisticActor``).
        frames_per_batch: samples per batch (envs × steps).
        frames: how many frames the run still needs (the collector is sized to that many batches,
            one more ahead: the batch in flight when a run ends is what a continuation trains on).
        ahead: collect the next batch in a worker thread while the learner updates.
        seed: seeds the collection copy's generator (``ahead``, or a gSDE actor). The trainer passes the run's
            seed, which also seeds torch's global generator: the same sequence, drawn from at other
            positions (the global one has drawn the networks' initialisation and the cloning first).
        threads: torch intra-op threads of the worker thread (0 = torch's default).
        device, compile_policy: passed to the collector.
    """

    def __init__(self, env: EnvBase, actor: TensorDictModuleBase, frames_per_batch: int, frames: int, *,
                 ahead: bool, seed: int, threads: int = 0, device: torch.device | str = "cpu",
                 compile_policy: bool = False) -> None:
        self.actor = actor
        gsde = state_dependent_body(actor) is not None
        self.behaviour = GeneratorPolicy(actor, seed) if ahead or gsde else None
        n_batches = max(1, math.ceil(frames / frames_per_batch)) + int(ahead)
        self.collector = Collector(
            env,
            actor if self.behaviour is None else self.behaviour,
            frames_per_batch=frames_per_batch,
            total_frames=n_batches * frames_per_batch,
            device=device,
            compile_policy=compile_policy or None,
            auto_register_policy_transforms=False,
        )
        self._batches = iter(self.collector)
        self._pool = ThreadPoolExecutor(1, initializer=_set_threads, initargs=(threads,)) if ahead else None
        self._pending: Future | None = None  # the batch in flight
        self._ready: TensorDictBase | None = None  # the next batch, collected

    def prefetch(self) -> None:
        """Start collecting the next batch with the actor's weights as they are now (``ahead`` only)."""
        if self._pool is None or self._pending is not None or self._ready is not None:
            return
        self._start_behaviour()
        self._pending = self._pool.submit(self._collect)

    def _start_behaviour(self) -> None:
        self.behaviour.load_from(self.actor)
        self.behaviour.renew_noise()

    def _collect(self) -> TensorDictBase:
        # the collector sets the (process-wide) interaction type around each batch: kept to this
        # thread, so that the learner's and the evaluations' probabilistic modules never see it
        with set_interaction_type(InteractionType.RANDOM, thread_local=True):
            return next(self._batches)

    def settle(self) -> None:
        """Wait for the batch in flight (before anything else uses the machine, the env or the actor's copy)."""
        if self._pending is not None:
            pending, self._pending = self._pending, None
            self._ready = pending.result()

    def take(self) -> TensorDictBase:
        """The next batch: the one collected ahead, or one collected now with the actor's current weights."""
        if self._pool is None:
            if self.behaviour is not None:
                self._start_behaviour()
            return next(self._batches)
        self.prefetch()
        self.settle()
        ready, self._ready = self._ready, None
        return ready

    def state_dict(self) -> dict[str, Any]:
        """The collection copy's generator and the batch collected ahead (None in line; empty without the
        copy); settles first."""
        if self.behaviour is None:
            return {}
        self.settle()
        ready = None if self._ready is None else {"batch": self._ready.to_dict(), "size": list(self._ready.batch_size)}
        return {"behaviour_rng": self.behaviour.generator.get_state(), "ahead_batch": ready}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output."""
        if self.behaviour is None:
            return
        if state.get("behaviour_rng") is not None:
            self.behaviour.generator.set_state(state["behaviour_rng"])
        ready = state.get("ahead_batch")
        self._ready = None if ready is None else TensorDict.from_dict(ready["batch"], batch_size=ready["size"])

    def shutdown(self) -> None:
        """Wait for a batch in flight and drop it; stop the worker thread and the collector."""
        self.settle()
        self._ready = None
        if self._pool is not None:
            self._pool.shutdown()
        self.collector.shutdown()


def _set_threads(threads: int) -> None:
    if threads:
        torch.set_num_threads(threads)
