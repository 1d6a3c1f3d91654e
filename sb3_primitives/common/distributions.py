"""Action distributions of an ensemble of primitives (docs/DESIGN.md §1).

Each primitive's decoder ``pi_k(a | z_k)`` is one of SB3's own distributions (Categorical, MultiCategorical,
Bernoulli, diagonal Gaussian), evaluated for all primitives at once on a ``(batch * K)`` flattened batch. The ensemble
acts by one of three selection modes:

============  ==================================  =============================================
mode          action                              log-prob
============  ==================================  =============================================
``mixture``   ``a ~ sum_k alpha_k pi_k``          ``log sum_k alpha_k pi_k(a)``
``sample``    ``k ~ alpha``, ``a ~ pi_k``         ``log alpha_k + log pi_k(a)`` (stored k)
``argmax``    ``k = argmax alpha``, ``a ~ pi_k``  ``log pi_k(a)`` (stored k)
============  ==================================  =============================================

Entropy: a mixture of categoricals is a categorical, so its entropy is exact. Other mixtures have none in closed
form; this package uses the concavity lower bound ``sum_k alpha_k H(pi_k)`` (differentiable, never above the true
entropy). ``sample`` with a stored k uses the exact entropy of the pair (k, a): ``H(alpha) + sum_k alpha_k H(pi_k)``.

Deterministic actions (``act(deterministic=True)``) of a Box action space follow ``deterministic_action``:

============  =================================================================================================
rule          action
============  =================================================================================================
``argmax``    the mean ``mu_k`` of the primitive ``k = argmax alpha`` (the only rule of the other action spaces)
``mean``      the mixture's mean ``sum_k alpha_k mu_k``
``mode``      the mixture's mode, searched by ``MODE_ITERATIONS`` mean-shift steps from every ``mu_k``
============  =================================================================================================

With ``selection="argmax"`` the acting law is ``pi_{argmax alpha}`` alone, so every rule gives its mean.
"""

import math
from typing import TypeVar

import torch as th
from gymnasium import spaces
from stable_baselines3.common.distributions import (
    CategoricalDistribution,
    DiagGaussianDistribution,
    Distribution,
    make_proba_distribution,
)

SELECTION_MODES = ("mixture", "sample", "argmax")
DETERMINISTIC_ACTIONS = ("argmax", "mean", "mode")
MODE_ITERATIONS = 10  # mean-shift steps of the "mode" rule, from each component mean
LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0

SelfPrimitiveMixture = TypeVar("SelfPrimitiveMixture", bound="PrimitiveMixtureDistribution")


def sample_categorical(logits: th.Tensor) -> th.Tensor:
    """
    One exact sample per row of a categorical given by (unnormalised) log-probabilities over the last axis,
    by the Gumbel-max trick: ``argmax(logits + G)``, ``G = -log(E)``, ``E ~ Exp(1)`` (no ``multinomial`` checks).

    :param logits: ``(..., n)``
    :return: ``(...)`` long indices
    """
    return (logits - th.empty_like(logits).exponential_().log()).argmax(-1)


def n_action_params(action_space: spaces.Space) -> int:
    """:return: number of decoder outputs per primitive for ``action_space`` (logits or Gaussian means)."""
    if isinstance(action_space, spaces.Discrete):
        return int(action_space.n)
    if isinstance(action_space, spaces.MultiDiscrete):
        return int(sum(action_space.nvec))
    if isinstance(action_space, spaces.MultiBinary):
        return int(action_space.n) if isinstance(action_space.n, int) else int(sum(action_space.n))
    if isinstance(action_space, spaces.Box):
        return int(spaces.flatdim(action_space))
    raise TypeError(
        f"action_space must be Discrete, MultiDiscrete, MultiBinary or Box, got {type(action_space).__name__} "
        "(Dict and Tuple action spaces are not supported)"
    )


class PrimitiveMixtureDistribution(Distribution):
    """
    The action distribution of K primitives combined by a selection mode.

    :param action_space: The environment's action space
    :param selection: ``"mixture"``, ``"sample"`` or ``"argmax"``
    :param deterministic_action: The deterministic action of a Box action space: ``"argmax"`` (the mean of the
        primitive with the largest alpha), ``"mean"`` (the mixture's mean) or ``"mode"`` (the mixture's mode; see
        :meth:`mixture_mode`). Other action spaces always use ``"argmax"`` (the acting primitive's mode)
    """

    def __init__(self, action_space: spaces.Space, selection: str = "mixture", deterministic_action: str = "argmax") -> None:
        super().__init__()
        if selection not in SELECTION_MODES:
            raise ValueError(f"selection must be one of {SELECTION_MODES}, got {selection!r}")
        if deterministic_action not in DETERMINISTIC_ACTIONS:
            raise ValueError(f"deterministic_action must be one of {DETERMINISTIC_ACTIONS}, got {deterministic_action!r}")
        self.action_space = action_space
        self.selection = selection
        self.deterministic_action = deterministic_action
        self.base: Distribution = make_proba_distribution(action_space)
        self.is_categorical = isinstance(self.base, CategoricalDistribution)
        assert action_space.shape is not None  # make_proba_distribution took it: Box, Discrete, MultiDiscrete, MultiBinary
        self.action_shape: tuple[int, ...] = () if isinstance(action_space, spaces.Discrete) else tuple(action_space.shape)
        self.flat_action_shape = (
            (n_action_params(action_space),) if isinstance(action_space, spaces.Box) else self.action_shape
        )
        self.log_alpha: th.Tensor
        self.chosen: th.Tensor | None = None  # set once by proba_distribution, never mutated afterwards
        self.n_primitives = 0
        self.batch_size = 0

    def proba_distribution_net(self, *args, **kwargs):
        raise NotImplementedError("The decoders are built by InfoBottleneckEnsemblePolicy (one batched module).")

    def proba_distribution(
        self: SelfPrimitiveMixture,
        action_params: th.Tensor,
        log_alpha: th.Tensor,
        log_std: th.Tensor | None = None,
        chosen: th.Tensor | None = None,
    ) -> SelfPrimitiveMixture:
        """
        :param action_params: Decoder outputs ``(batch, K, n_params)`` (logits, or Gaussian means)
        :param log_alpha: Log selection weights ``(batch, K)``
        :param log_std: Gaussian log-std per primitive ``(K, action_dim)`` (Box only)
        :param chosen: The primitive that acted ``(batch,)``, if known (stored in the rollout): the distribution is then
            the one of the pair (k, a), so ``sample`` mode uses the joint log-prob ``log alpha_k + log pi_k(a)`` and
            ``argmax`` mode ``log pi_k(a)`` with that k. None: the marginal over k (what SB3's algorithms see)
        :return: self
        """
        batch, n_prim, n_params = action_params.shape
        self.batch_size, self.n_primitives = batch, n_prim
        self.log_alpha = log_alpha
        self.chosen = chosen
        flat = action_params.reshape(batch * n_prim, n_params)
        if isinstance(self.base, DiagGaussianDistribution):
            assert log_std is not None, "a Box action space needs log_std"
            log_std = log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)
            log_std = log_std.unsqueeze(0).expand(batch, -1, -1).reshape(batch * n_prim, n_params)
            self.base.proba_distribution(flat, log_std)
        elif self.is_categorical:
            self.logits = th.log_softmax(action_params, dim=-1)  # (B, K, n): fast path, no torch.distributions
        else:
            self.base.proba_distribution(action_logits=flat)
        return self

    # --- per-primitive quantities -------------------------------------------------------------------------------
    def _expand_actions(self, actions: th.Tensor) -> th.Tensor:
        batch, n_prim = self.batch_size, self.n_primitives
        shape = self.flat_action_shape  # a Box's Gaussian is over the flattened action (2-D Box spaces)
        actions = actions.reshape(batch, *shape)
        return actions.unsqueeze(1).expand(batch, n_prim, *shape).reshape(batch * n_prim, *shape)

    def primitive_log_prob(self, actions: th.Tensor) -> th.Tensor:
        """:return: ``log pi_k(a)`` for every primitive, ``(batch, K)``."""
        if self.is_categorical:
            index = actions.reshape(self.batch_size, 1, 1).long().expand(-1, self.n_primitives, 1)
            return self.logits.gather(-1, index).squeeze(-1)
        return self.base.log_prob(self._expand_actions(actions)).reshape(self.batch_size, self.n_primitives)

    def primitive_entropy(self) -> th.Tensor:
        """:return: ``H(pi_k)`` for every primitive, ``(batch, K)``."""
        if self.is_categorical:
            return -(self.logits.exp() * self.logits).sum(-1)
        entropy = self.base.entropy()
        assert entropy is not None
        return entropy.reshape(self.batch_size, self.n_primitives)

    def primitive_actions(self, deterministic: bool = False) -> th.Tensor:
        """:return: one action of every primitive, ``(batch, K, *action_shape)``."""
        if self.is_categorical:
            return self.logits.argmax(-1) if deterministic else sample_categorical(self.logits)
        actions = self.base.get_actions(deterministic=deterministic)
        return actions.reshape(self.batch_size, self.n_primitives, *self.action_shape)

    def select_primitive(self, deterministic: bool = False) -> th.Tensor:
        """:return: the acting primitive, ``(batch,)``: ``argmax alpha`` if deterministic or ``argmax`` mode."""
        if deterministic or self.selection == "argmax":
            return self.log_alpha.argmax(-1)
        return sample_categorical(self.log_alpha)

    def gather_primitive(self, values: th.Tensor, chosen: th.Tensor) -> th.Tensor:
        """:return: ``values[b, chosen[b]]`` for a ``(batch, K, ...)`` tensor."""
        index = chosen.reshape(-1, 1, *([1] * (values.dim() - 2))).expand(-1, 1, *values.shape[2:])
        return values.gather(1, index).squeeze(1)

    # --- combined log-prob from per-primitive terms (also used with isolated gradients) ----------------------------
    def combine_log_prob(self, log_alpha: th.Tensor, log_pi: th.Tensor, chosen: th.Tensor | None) -> th.Tensor:
        """
        The ensemble's log-prob from ``log alpha`` and ``log pi_k(a)`` (both ``(..., K)``).

        :param chosen: The acting primitive (``(batch,)``), or None for the marginal / recomputed argmax
        :return: log-prob of shape ``(...)``
        """
        if self.selection == "mixture" or (self.selection == "sample" and chosen is None):
            return th.logsumexp(log_alpha + log_pi, dim=-1)
        if chosen is None:  # argmax mode without a stored choice: recompute it
            chosen = log_alpha.argmax(-1)
        index = chosen.reshape(chosen.shape[0], *([1] * (log_pi.dim() - 1)))
        index = index.expand(*log_pi.shape[:-1], 1)
        picked = log_pi.gather(-1, index).squeeze(-1)
        if self.selection == "sample":
            picked = picked + log_alpha.gather(-1, index).squeeze(-1)
        return picked

    # --- SB3's Distribution API ----------------------------------------------------------------------------------
    def log_prob(self, actions: th.Tensor) -> th.Tensor:
        return self.combine_log_prob(self.log_alpha, self.primitive_log_prob(actions), self.chosen)

    def entropy(self) -> th.Tensor:
        alpha = self.log_alpha.exp()
        if self.selection == "argmax":
            chosen = self.chosen if self.chosen is not None else self.log_alpha.argmax(-1)
            return self.gather_primitive(self.primitive_entropy(), chosen)
        if self.selection == "mixture" and self.is_categorical:
            log_mix = th.logsumexp(self.log_alpha.unsqueeze(-1) + self.logits, dim=1)  # exact: a categorical
            return -(log_mix.exp() * log_mix).sum(-1)
        lower_bound = (alpha * self.primitive_entropy()).sum(-1)
        if self.selection == "sample" and self.chosen is not None:
            return lower_bound - (alpha * self.log_alpha).sum(-1)  # H(k, a) = H(alpha) + sum_k alpha_k H(pi_k)
        return lower_bound

    # --- deterministic actions of a Gaussian mixture (Box) ------------------------------------------------------------
    def _gaussian_components(self) -> tuple[th.Tensor, th.Tensor]:
        """:return: the primitives' Gaussian means and standard deviations, each ``(batch, K, action_dim)``."""
        normal = self.base.distribution
        assert isinstance(normal, th.distributions.Normal), "deterministic_action rules need a Gaussian (Box) action space"
        shape = (self.batch_size, self.n_primitives, -1)
        return normal.mean.reshape(shape), normal.stddev.reshape(shape)

    def mixture_log_density(self, points: th.Tensor) -> th.Tensor:
        """
        :param points: Flat actions ``(batch, C, action_dim)``
        :return: ``log alpha_j + log N(x_c; mu_j, sigma_j)`` for every point c and primitive j, ``(batch, C, K)``
            (their logsumexp over the last axis is the mixture's log-density)
        """
        means, stds = self._gaussian_components()
        scaled = (points.unsqueeze(2) - means.unsqueeze(1)) / stds.unsqueeze(1)
        log_normal = (-0.5 * scaled.pow(2) - stds.log().unsqueeze(1) - 0.5 * math.log(2 * math.pi)).sum(-1)
        return self.log_alpha.unsqueeze(1) + log_normal

    def mixture_mean(self) -> th.Tensor:
        """:return: the mixture's mean ``sum_k alpha_k mu_k``, ``(batch, action_dim)`` (Box)."""
        means, _ = self._gaussian_components()
        return (self.log_alpha.exp().unsqueeze(-1) * means).sum(1)

    def mixture_mode(self, n_iterations: int = MODE_ITERATIONS) -> th.Tensor:
        """
        The mixture's mode (Box), searched from every component mean by the fixed-point (mean-shift) iteration of a
        Gaussian mixture: ``x <- (sum_j w_j(x) / sigma_j^2)^-1 sum_j w_j(x) mu_j / sigma_j^2`` per dimension, with the
        responsibilities ``w_j(x)`` proportional to ``alpha_j N(x; mu_j, sigma_j)``. Of all the points visited
        (the K means included) the one with the highest mixture density is returned, so the result is never less
        dense than the best component mean; ``n_iterations=0`` is that component mean.

        :param n_iterations: Mean-shift steps from each component mean
        :return: ``(batch, action_dim)``
        """
        means, stds = self._gaussian_components()
        precision = stds.pow(-2).unsqueeze(1)  # (B, 1, K, D)
        weighted_means = precision * means.unsqueeze(1)
        points, visited = means, [means]
        for _ in range(n_iterations):
            weights = th.softmax(self.mixture_log_density(points), dim=-1).unsqueeze(-1)  # (B, C, K, 1)
            points = (weights * weighted_means).sum(2) / (weights * precision).sum(2)
            visited.append(points)
        candidates = th.cat(visited, dim=1)  # (B, K * (n_iterations + 1), D)
        best = th.logsumexp(self.mixture_log_density(candidates), dim=-1).argmax(-1)
        return self.gather_primitive(candidates, best)

    def act(self, deterministic: bool = False) -> tuple[th.Tensor, th.Tensor]:
        """
        Select a primitive and let it act (the distribution is not changed).

        Deterministic with a Box action space and ``deterministic_action`` ``"mean"`` or ``"mode"`` (and a
        ``mixture`` / ``sample`` selection): the mixture's mean or mode; the acting primitive returned is still
        ``argmax alpha`` (the action is not one primitive's).

        :param deterministic: ``argmax alpha`` and the primitive's mode (Box: see ``deterministic_action``)
        :return: the actions ``(batch, *action_shape)`` and the acting primitive ``(batch,)``
        """
        if (
            deterministic
            and self.deterministic_action != "argmax"
            and self.selection != "argmax"
            and isinstance(self.base, DiagGaussianDistribution)
        ):
            actions = self.mixture_mean() if self.deterministic_action == "mean" else self.mixture_mode()
            return actions.reshape(self.batch_size, *self.action_shape), self.log_alpha.argmax(-1)
        if self.is_categorical and not deterministic and self.selection != "argmax":
            # (k, a) ~ alpha_k pi_k(a) in one draw over the K * n joint outcomes (same law as k ~ alpha, a ~ pi_k)
            n = self.logits.shape[-1]
            flat = sample_categorical(
                (self.log_alpha.unsqueeze(-1) + self.logits).reshape(self.batch_size, self.n_primitives * n)
            )
            return flat % n, flat // n
        chosen = self.select_primitive(deterministic)
        return self.gather_primitive(self.primitive_actions(deterministic), chosen), chosen

    def log_prob_with_choice(self, actions: th.Tensor, chosen: th.Tensor) -> th.Tensor:
        """
        :param actions: Actions ``(batch, *action_shape)``
        :param chosen: The primitive that acted ``(batch,)``
        :return: the log-prob the update uses for (chosen, actions): joint in ``sample`` mode, ``log pi_k(a)`` in
            ``argmax`` mode, the mixture's in ``mixture`` mode (as if the distribution was built with ``chosen``)
        """
        return self.combine_log_prob(self.log_alpha, self.primitive_log_prob(actions), chosen)

    def get_actions(self, deterministic: bool = False) -> th.Tensor:
        return self.act(deterministic)[0]

    def sample(self) -> th.Tensor:
        return self.get_actions(deterministic=False)

    def mode(self) -> th.Tensor:
        """The deterministic action: the most informed primitive's mode (Box: as ``deterministic_action`` says)."""
        return self.get_actions(deterministic=True)

    def actions_from_params(self, *args, deterministic: bool = False, **kwargs) -> th.Tensor:
        self.proba_distribution(*args, **kwargs)
        return self.get_actions(deterministic=deterministic)

    def log_prob_from_params(self, *args, **kwargs) -> tuple[th.Tensor, th.Tensor]:
        actions = self.actions_from_params(*args, **kwargs)
        return actions, self.log_prob(actions)


__all__ = [
    "DETERMINISTIC_ACTIONS",
    "LOG_STD_MAX",
    "LOG_STD_MIN",
    "MODE_ITERATIONS",
    "SELECTION_MODES",
    "PrimitiveMixtureDistribution",
    "n_action_params",
]
