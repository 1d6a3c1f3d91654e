"""The competitive update of one minibatch, every term in one place (paper eq. 5; docs/DESIGN.md §2).

:func:`primitive_losses` builds the loss that PrimitivesPPO and PrimitivesA2C minimise; they differ only in the
surrogate they pass in (PPO's clipped ratio, A2C's log-prob). Per primitive k (paper eq. 5)::

    J_k = E[r_k] - beta_ind L_k - beta_reg L_reg,   r_k = alpha_k r,   L_reg = sum_j alpha_j L_j

and the minimised loss is::

    loss = sum_k surrogate_k(A_k)                  E[r_k] through pi (k-isolated log-prob, own advantage A_k);
                                                   reward_split=False (default): surrogate(A), A = sum_k A_k
         + reward_share_coef * share_loss          E[r_k] through alpha_k (the reward split's direct gradient);
                                                   its rewards / std(A) when the advantages are normalised
         + vf_coef * sum_k (V_k - R_k)^2           K value heads on their reward shares
         + ent_coef * (-H(pi))
         + beta_ind * mean_B sum_k L_k
         + beta_reg * mean_B L_reg
         + balance_coef * (ln K - H(mean_B alpha))   the selection's balance over the batch (not in the paper);
                                                   with balance_horizon > 1, over the running usage of the past rollouts
         + coherence_coef * KL(alpha(s_{t-1}) || alpha(s_t))   the selection's persistence (not in the paper)
         + selection_trust_coef * KL(alpha_old(s) || alpha(s))   a trust region on the selection between
                                                   rollouts (PPO; not in the paper)
"""

from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces
from torch.nn import functional as F

from sb3_primitives.common.distributions import PrimitiveMixtureDistribution


def isolate(x: th.Tensor) -> th.Tensor:
    """
    ``M[b, k, j] = x[b, j]`` with only the diagonal ``j == k`` carrying gradient (docs/DESIGN.md §2).

    Row k is the same tensor as ``x`` in value, but gradients flow only through ``x[:, k]``: computing a loss from row
    k moves only primitive k's parameters.

    :param x: ``(B, K)``
    :return: ``(B, K, K)``
    """
    eye = th.eye(x.shape[-1], dtype=th.bool, device=x.device)
    return th.where(eye, x.unsqueeze(1), x.detach().unsqueeze(1))  # one op; gradient on the diagonal only


def isolated_log_alpha(gate_logits: th.Tensor, gating: str) -> th.Tensor:
    """
    :param gate_logits: ``L / tau`` (information gating) or the gate network's logits ``(B, K)``
    :param gating: ``"information"`` or ``"learned"``
    :return: ``(B, K, K)`` log-weights, row k seen by primitive k. A learned gate belongs to no primitive: it stays
        differentiable in every row, so its gradient is ``sum_k A_k d/dg = A d/dg`` (the joint one).
    """
    if gating == "information":
        rows = isolate(gate_logits)
    else:
        rows = gate_logits.unsqueeze(1).expand(-1, gate_logits.shape[-1], -1)
    return th.log_softmax(rows, dim=-1)


def isolated_log_prob(
    distribution: PrimitiveMixtureDistribution,
    gate_logits: th.Tensor,
    log_pi: th.Tensor,
    chosen: th.Tensor | None,
    gating: str = "information",
) -> th.Tensor:
    """
    The update log-prob computed K times, once per primitive, with every other primitive's ``L_j`` and ``log pi_j``
    detached: identical forward values, gradients isolated per primitive.

    :param distribution: The ensemble's distribution (gives the selection mode)
    :param gate_logits: ``(B, K)``
    :param log_pi: ``log pi_k(a)`` ``(B, K)``
    :param chosen: The stored acting primitive ``(B,)``
    :param gating: ``"information"`` or ``"learned"``
    :return: ``(B, K)``: column k is the log-prob through which only primitive k learns
    """
    return distribution.combine_log_prob(isolated_log_alpha(gate_logits, gating), isolate(log_pi), chosen)


def information_terms(info_costs: th.Tensor, alpha: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    """
    Paper eq. 5's information terms, averaged over the batch.

    :param info_costs: ``L_k`` ``(B, K)``
    :param alpha: Selection weights ``(B, K)``
    :return: ``mean_B sum_k L_k`` (for beta_ind) and ``mean_B L_reg`` with ``L_reg = sum_k alpha_k L_k`` (§3.3, for
        beta_reg; equal to ``LSE(L) - H(alpha)`` when ``alpha = softmax(L)``, appendix A)
    """
    return info_costs.sum(-1).mean(), (alpha * info_costs).sum(-1).mean()


def l_reg_lse_form(info_costs: th.Tensor) -> th.Tensor:
    """``L_reg = LSE(L) - H(alpha)`` with ``alpha = softmax(L)`` (paper appendix A), per sample ``(B,)``."""
    log_alpha = th.log_softmax(info_costs, dim=-1)
    entropy = -(log_alpha.exp() * log_alpha).sum(-1)
    return th.logsumexp(info_costs, dim=-1) - entropy


def selection_temperature(
    info_costs: th.Tensor, target_entropy: float, low: float = 1e-4, high: float = 1e4, n_iter: int = 50
) -> float:
    """
    The temperature tau at which ``alpha = softmax(L / tau)`` has the mean entropy ``target_entropy`` over a set of
    states (bisection on ``log tau``: the mean entropy grows with tau). ``temperature="auto"`` sets it before every
    rollout from the previous rollout's ``L_k`` (docs/DESIGN.md §1): the selection's sharpness is then fixed by the
    target and not by the cost's scale, which the paper leaves open.

    :param info_costs: ``L_k`` of the states ``(N, K)``
    :param target_entropy: Target mean ``H(alpha)`` in nats, in ``(0, ln K)``
    :param low: Smallest tau returned (where even it leaves the entropy above the target: costs all but equal)
    :param high: Largest tau returned
    :param n_iter: Bisection steps
    :return: tau
    """
    costs = info_costs.detach().double()
    centred = costs - costs.mean(-1, keepdim=True)

    def entropy(log_tau: float) -> float:
        log_alpha = th.log_softmax(centred * float(np.exp(-log_tau)), dim=-1)
        return float(-(log_alpha.exp() * log_alpha).sum(-1).mean())

    lo, hi = float(np.log(low)), float(np.log(high))
    if entropy(lo) >= target_entropy:
        return low
    if entropy(hi) <= target_entropy:
        return high
    for _ in range(n_iter):
        mid = 0.5 * (lo + hi)
        if entropy(mid) > target_entropy:
            hi = mid
        else:
            lo = mid
    return float(np.exp(0.5 * (lo + hi)))


def balance_loss(alpha: th.Tensor, usage: th.Tensor | None = None, rate: float = 1.0) -> th.Tensor:
    """
    ``ln K - H(mean_B alpha)``: 0 when the primitives are selected equally often over the batch, ``ln K`` when one
    primitive takes every state. Unlike ``L_reg``'s ``-H(alpha)`` (per state, which flattens alpha in every state)
    it does not oppose a sharp selection; with a sharp selection, ``H(mean alpha) - mean H(alpha)`` is the mutual
    information of primitive and state (docs/DESIGN.md §1).

    With a running ``usage`` (``balance_horizon`` > 1: the mean alpha of the past rollouts, a fixed target) the
    balance is that of the long run, ``(ln K - H(p)) / rate`` with ``p = (1 - rate) usage + rate mean_B alpha``:
    its gradient is the batch version's at ``p``, so a batch whose states are not a balanced sample of the task (a
    rollout of 8 episodes holding 6 of one context) is not pushed to share them out.

    :param alpha: ``(B, K)`` selection weights
    :param usage: ``(K,)`` the running usage, or None (the batch's own balance)
    :param rate: The running average's rate ``1 / balance_horizon``, in (0, 1]
    :return: scalar loss
    """
    mean_alpha = alpha.mean(0)
    if usage is not None and rate < 1.0:
        mean_alpha = (1.0 - rate) * usage.to(mean_alpha) + rate * mean_alpha
    entropy = -(mean_alpha * th.log(mean_alpha.clamp_min(1e-12))).sum()
    balance = float(np.log(alpha.shape[-1])) - entropy
    return balance / rate if usage is not None and rate < 1.0 else balance


def coherence_loss(log_alpha: th.Tensor, previous_alpha: th.Tensor) -> th.Tensor:
    """
    ``mean KL(alpha(s_{t-1}) || alpha(s_t))`` over the steps that have a previous step in their episode (the rollout's
    stored ``alpha(s_{t-1})``, a fixed target): the selection is pulled toward its predecessor's, so that a primitive
    keeps the states that follow one another (docs/DESIGN.md §1; not in the paper).

    :param log_alpha: ``log alpha(s_t)`` ``(B, K)``
    :param previous_alpha: ``alpha(s_{t-1})`` ``(B, K)``, zeros for a step without a predecessor
    :return: scalar loss (0 when no step has a predecessor)
    """
    has_previous = previous_alpha.sum(-1) > 0.5
    if not bool(has_previous.any()):
        return th.zeros((), device=log_alpha.device)
    return selection_trust_loss(log_alpha[has_previous], previous_alpha[has_previous])  # the same KL to a fixed target


def selection_trust_loss(log_alpha: th.Tensor, old_alpha: th.Tensor) -> th.Tensor:
    """
    ``mean_B KL(alpha_old(s) || alpha(s))``, ``alpha_old`` the selection stored when the step was collected (a fixed
    target): a trust region on the selection, so that which primitive owns a state moves little within one update
    (docs/DESIGN.md §1, "A trust region on the selection"; not in the paper). PPO's clip bounds the joint policy's
    ratio, not how the selection is shared out between the primitives. 0, with a 0 gradient, at the rollout's
    parameters: with A2C's single step it does nothing.

    :param log_alpha: ``log alpha(s)`` ``(B, K)``
    :param old_alpha: ``alpha_old(s)`` ``(B, K)``
    :return: scalar loss
    """
    return (old_alpha * (th.log(old_alpha.clamp_min(1e-12)) - log_alpha)).sum(-1).mean()


REWARD_SHARE_BASELINES = ("mean", "none")
REWARD_SHARE_SCALES = ("advantage", "none")


def reward_share_loss(
    gate_logits: th.Tensor,
    env_rewards: th.Tensor,
    baseline: str = "mean",
    log_alpha_rows: th.Tensor | None = None,
    scale: th.Tensor | None = None,
) -> th.Tensor:
    """
    ``-mean_t sum_k (r_t - b) alpha_k(s_t)`` with k-isolated alpha: the direct gradient of the reward share
    ``r_k = alpha_k r`` (§3.2). A primitive that requests more information where more reward comes gets more of it.
    The baseline ``b`` (``"mean"``: the batch's mean reward, the default) is this package's choice: with ``"none"``
    (b = 0), a constant reward (CartPole) makes every primitive raise its own ``L_k`` without bound, since each gains
    ``alpha_k`` at no one's visible cost (measured: mean L_k ~2700 nats after 5k PPO steps on CartPole).

    :param gate_logits: ``L / tau`` ``(B, K)``
    :param env_rewards: Environment rewards ``(B,)``
    :param baseline: ``"mean"`` or ``"none"``
    :param log_alpha_rows: ``isolated_log_alpha(gate_logits, "information")`` if already computed
    :param scale: Divides the (centred) rewards: the advantages' std with ``reward_share_scale="advantage"``
    :return: scalar loss
    """
    if log_alpha_rows is None:
        log_alpha_rows = isolated_log_alpha(gate_logits, "information")
    own_alpha = log_alpha_rows.diagonal(dim1=1, dim2=2).exp()  # (B, K): alpha_k, differentiable through L_k only
    rewards = env_rewards - env_rewards.mean() if baseline == "mean" else env_rewards
    if scale is not None:  # after centring: a constant reward gives exactly 0
        rewards = rewards / scale
    return -(own_alpha * rewards.unsqueeze(-1)).sum(-1).mean()


def reward_share_covariance(alpha: th.Tensor, env_rewards: th.Tensor) -> th.Tensor:
    """
    ``sum_k |cov_t(alpha_k, r_t)|``: how unevenly the reward is shared (the ``train/reward_share_cov`` log key). The
    reward-share loss is ``-sum_k cov(alpha_k, r)`` with the mean baseline, whose value is 0 by construction (the
    covariances cancel since ``sum_k alpha_k = 1``); only its gradient moves alpha. This is 0 when the reward does not
    depend on who is selected and grows as some primitives are selected where the reward is.

    :param alpha: ``(B, K)`` selection weights
    :param env_rewards: ``(B,)``
    :return: scalar (no gradient)
    """
    with th.no_grad():
        centred = env_rewards - env_rewards.mean()
        return (alpha * centred.unsqueeze(-1)).mean(0).abs().sum()


def ppo_surrogate(
    log_prob_k: th.Tensor,
    old_log_prob: th.Tensor,
    advantages_k: th.Tensor,
    clip_range: float,
    weights: th.Tensor | None = None,
    total: th.Tensor | None = None,
) -> tuple[th.Tensor, th.Tensor]:
    """
    PPO's clipped surrogate, one per primitive with its own advantage, summed over primitives: the one clipped
    surrogate of the package (the primitives, Option-Critic's two levels, MLSH's two levels).

    :param log_prob_k: ``(B, K)`` isolated log-probs (or ``(B, 1)``: the joint one, or a flat policy's)
    :param old_log_prob: ``(B,)``
    :param advantages_k: ``(B, K)`` (or ``(B, 1)``)
    :param clip_range: PPO's epsilon
    :param weights: ``(B,)``: the loss is the weighted sum over the batch instead of its mean (MLSH: a mean per
        sub-policy; Option-Critic: a mask)
    :param total: With ``weights``: the weighted sum is divided by it (Option-Critic: the number of masked samples)
    :return: the loss and the ratio ``(B, K)``
    """
    ratio = th.exp(log_prob_k - old_log_prob.unsqueeze(-1))
    policy_loss_1 = advantages_k * ratio
    policy_loss_2 = advantages_k * th.clamp(ratio, 1 - clip_range, 1 + clip_range)
    objective = th.min(policy_loss_1, policy_loss_2).sum(-1)
    if weights is None:
        return -objective.mean(), ratio
    loss = -(objective * weights).sum()
    return (loss if total is None else loss / total), ratio


def a2c_surrogate(log_prob_k: th.Tensor, advantages_k: th.Tensor) -> th.Tensor:
    """
    A2C's policy-gradient loss, one per primitive with its own advantage, summed over primitives.

    :param log_prob_k: ``(B, K)`` isolated log-probs (or ``(B, 1)``: the joint one)
    :param advantages_k: ``(B, K)`` (or ``(B, 1)``)
    :return: the loss
    """
    return -(advantages_k * log_prob_k).sum(-1).mean()


ADVANTAGE_NORMALIZATIONS = ("shared", "per_primitive")


def normalize_advantages(advantages_k: th.Tensor, mode: str = "shared") -> th.Tensor:
    """
    Center each primitive's advantage and scale it.

    ``"shared"`` (default): one factor for all, the std of the total advantage: a rarely active primitive keeps a small
    advantage, and the normalised totals equal SB3's normalised advantage. ``"per_primitive"``: each by its own std, so
    every primitive's surrogate has SB3's scale whatever its share of the reward (about 1 / K of it at uniform alpha).

    :param advantages_k: ``(B, K)``
    :param mode: ``"shared"`` or ``"per_primitive"``
    :return: ``(B, K)``
    """
    centered = advantages_k - advantages_k.mean(0, keepdim=True)
    if mode == "per_primitive":
        return centered / (advantages_k.std(0, keepdim=True) + 1e-8)
    return centered / (advantages_k.sum(-1).std() + 1e-8)


class LossCoefficients(NamedTuple):
    """The weights of paper eq. 5's terms and SB3's, and the choices that shape the update."""

    ent_coef: float
    vf_coef: float
    beta_ind: float
    beta_reg: float
    reward_share_coef: float
    reward_share_baseline: str = "mean"
    reward_split: bool = False
    reward_share_scale: str = "advantage"
    normalize_advantage: bool = True
    advantage_normalization: str = "shared"
    balance_coef: float = 0.0
    coherence_coef: float = 0.0
    selection_trust_coef: float = 0.0
    balance_usage: th.Tensor | None = None  # the running usage (balance_horizon > 1)
    balance_rate: float = 1.0


def loss_parts(losses: dict[str, th.Tensor], coefs: LossCoefficients) -> tuple[th.Tensor, th.Tensor]:
    """
    ``loss`` in two parts (their sum is ``loss`` up to rounding), for ``selection_grad_ratio`` (docs/DESIGN.md §1).

    :param losses: :func:`primitive_losses`' terms
    :param coefs: The weights they were computed with
    :return: SB3's terms (surrogate, entropy, value) and what the selection adds to them (the information,
        reward-share, balance, coherence and trust-region terms)
    """
    sb3 = losses["policy_loss"] + coefs.ent_coef * losses["entropy_loss"] + coefs.vf_coef * losses["value_loss"]
    selection = (
        coefs.beta_ind * losses["info_ind"]
        + coefs.beta_reg * losses["l_reg"]
        + coefs.reward_share_coef * losses["reward_share_loss"]
        + coefs.balance_coef * losses["balance_loss"]
        + coefs.coherence_coef * losses["coherence_loss"]
        + coefs.selection_trust_coef * losses["selection_trust_loss"]
    )
    return sb3, selection


Surrogate = Callable[[th.Tensor, th.Tensor, th.Tensor], tuple[th.Tensor, th.Tensor | None]]


def primitive_losses(
    policy: Any,
    rollout_data: Any,
    surrogate: Surrogate,
    coefs: LossCoefficients,
    clip_range_vf: float | None = None,
) -> dict[str, th.Tensor]:
    """
    Every term of one minibatch (module docstring): stored noise (``z = mu_new + sigma_new * eps_old``), the isolated
    competitive surrogate, the K value heads, the entropy, the information terms and the reward-share term.

    :param policy: An ``InfoBottleneckEnsemblePolicy``
    :param rollout_data: ``PrimitivesRolloutBufferSamples``
    :param surrogate: ``(log_prob_k (B, K'), old_log_prob (B,), advantages_k (B, K')) -> (loss, ratio or None)``
    :param coefs: Term weights and update choices
    :param clip_range_vf: PPO's value clipping (per head), or None
    :return: ``loss`` (the weighted sum) and each term by name, plus ``log_prob`` (detached) and ``ratio``
        (:func:`loss_parts` splits ``loss`` in SB3's terms and the selection's)
    """
    actions = rollout_data.actions
    if isinstance(policy.action_space, spaces.Discrete):
        # Convert discrete action from float to long
        actions = actions.long().flatten()
    outputs, distribution, log_pi = policy.evaluate_primitives(
        rollout_data.observations, actions, rollout_data.noise, rollout_data.chosen, getattr(rollout_data, "sequence", None)
    )
    values_k = outputs.values
    # Normalize advantage: one shared scale (docs/DESIGN.md §2)
    advantages_k = rollout_data.advantages_k
    share_scale = None
    if coefs.normalize_advantage and len(advantages_k) > 1:
        if coefs.reward_share_scale == "advantage":  # the share term keeps its ratio to the policy gradient (eq. 5)
            share_scale = advantages_k.sum(-1).std() + 1e-8
        advantages_k = normalize_advantages(advantages_k, coefs.advantage_normalization)

    # E[r_k] through pi: primitive k's log-prob with every other primitive detached, its own advantage
    information_gate = policy.gating == "information"
    log_alpha_rows = isolated_log_alpha(outputs.gate_logits, policy.gating) if coefs.reward_split or information_gate else None
    if coefs.reward_split:
        assert log_alpha_rows is not None
        log_prob_k = distribution.combine_log_prob(log_alpha_rows, isolate(log_pi), rollout_data.chosen)
        log_prob = log_prob_k[:, 0].detach()  # every column has the joint log-prob's value
    else:
        log_prob_k = distribution.combine_log_prob(outputs.log_alpha, log_pi, rollout_data.chosen).unsqueeze(-1)
        advantages_k = advantages_k.sum(-1, keepdim=True)
        log_prob = log_prob_k[:, 0].detach()
    policy_loss, ratio = surrogate(log_prob_k, rollout_data.old_log_prob, advantages_k)

    if clip_range_vf is None:
        # No clipping
        values_pred = values_k
    else:
        # Clip the difference between old and new value, per head
        values_pred = rollout_data.old_values_k + th.clamp(values_k - rollout_data.old_values_k, -clip_range_vf, clip_range_vf)
    # Value loss using the TD(gae_lambda) target of each primitive's share, summed over the K heads
    value_loss = F.mse_loss(rollout_data.returns_k, values_pred, reduction="none").sum(-1).mean()

    entropy_loss = -th.mean(distribution.entropy())

    # Paper eq. 5's information terms
    info_ind, info_reg = information_terms(outputs.info_costs, outputs.log_alpha.exp())
    # E[r_k] through alpha_k: the direct gradient of the reward split (information gating only)
    if information_gate and coefs.reward_share_coef > 0:
        share_loss = reward_share_loss(
            outputs.gate_logits, rollout_data.env_rewards, coefs.reward_share_baseline, log_alpha_rows, share_scale
        )
    else:
        share_loss = th.zeros((), device=log_prob.device)
    share_cov = reward_share_covariance(outputs.log_alpha.detach().exp(), rollout_data.env_rewards)

    loss = (
        policy_loss
        + coefs.ent_coef * entropy_loss
        + coefs.vf_coef * value_loss
        + coefs.beta_ind * info_ind
        + coefs.beta_reg * info_reg
        + coefs.reward_share_coef * share_loss
    )
    if coefs.balance_coef > 0:
        balance = balance_loss(outputs.log_alpha.exp(), coefs.balance_usage, coefs.balance_rate)
        loss = loss + coefs.balance_coef * balance
    else:
        balance = th.zeros((), device=log_prob.device)
    if coefs.coherence_coef > 0:
        coherence = coherence_loss(outputs.log_alpha, rollout_data.previous_alphas)
        loss = loss + coefs.coherence_coef * coherence
    else:
        coherence = th.zeros((), device=log_prob.device)
    if coefs.selection_trust_coef > 0:
        trust = selection_trust_loss(outputs.log_alpha, rollout_data.old_alphas)
        loss = loss + coefs.selection_trust_coef * trust
    else:
        trust = th.zeros((), device=log_prob.device)
    return dict(
        loss=loss,
        policy_loss=policy_loss,
        value_loss=value_loss,
        entropy_loss=entropy_loss,
        info_ind=info_ind,
        l_reg=info_reg,
        reward_share_loss=share_loss,
        reward_share_cov=share_cov,
        balance_loss=balance,
        coherence_loss=coherence,
        selection_trust_loss=trust,
        log_prob=log_prob,
        ratio=ratio if ratio is not None else th.ones_like(log_prob),
    )
