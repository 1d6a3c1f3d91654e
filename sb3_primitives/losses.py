"""The terms of the competitive update, shared by PrimitivesPPO and PrimitivesA2C (DESIGN.md §2)."""

import torch as th

from sb3_primitives.distributions import PrimitiveMixtureDistribution


def isolate(x: th.Tensor) -> th.Tensor:
    """
    ``M[b, k, j] = x[b, j]`` with only the diagonal ``j == k`` carrying gradient (DESIGN.md §2).

    Row k is the same tensor as ``x`` in value, but gradients flow only through ``x[:, k]``: computing a loss from row
    k moves only primitive k's parameters.

    :param x: ``(B, K)``
    :return: ``(B, K, K)``
    """
    detached = x.detach()
    return detached.unsqueeze(1) + th.diag_embed(x - detached)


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


REWARD_SHARE_BASELINES = ("mean", "none")


def reward_share_loss(gate_logits: th.Tensor, env_rewards: th.Tensor, baseline: str = "mean") -> th.Tensor:
    """
    ``-mean_t sum_k (r_t - b) alpha_k(s_t)`` with k-isolated alpha: the direct gradient of the reward share
    ``r_k = alpha_k r`` (§3.2). A primitive that requests more information where more reward comes gets more of it.
    The baseline ``b`` (``"mean"``: the batch's mean reward, the default) is this package's choice: with ``"none"``
    (b = 0), a constant reward (CartPole) makes every primitive raise its own ``L_k`` without bound, since each gains
    ``alpha_k`` at no one's visible cost (measured: mean L_k ~2700 nats after 5k PPO steps on CartPole).

    :param gate_logits: ``L / tau`` ``(B, K)``
    :param env_rewards: Environment rewards ``(B,)``
    :param baseline: ``"mean"`` or ``"none"``
    :return: scalar loss
    """
    own_alpha = isolated_log_alpha(gate_logits, "information").exp().diagonal(dim1=1, dim2=2)  # (B, K)
    rewards = env_rewards - env_rewards.mean() if baseline == "mean" else env_rewards
    return -(own_alpha * rewards.unsqueeze(-1)).sum(-1).mean()


def ppo_surrogate(
    log_prob_k: th.Tensor, old_log_prob: th.Tensor, advantages_k: th.Tensor, clip_range: float
) -> tuple[th.Tensor, th.Tensor]:
    """
    PPO's clipped surrogate, one per primitive with its own advantage, summed over primitives.

    :param log_prob_k: ``(B, K)`` isolated log-probs (or ``(B, 1)``: the joint one)
    :param old_log_prob: ``(B,)``
    :param advantages_k: ``(B, K)`` (or ``(B, 1)``)
    :param clip_range: PPO's epsilon
    :return: the loss and the ratio ``(B, K)``
    """
    ratio = th.exp(log_prob_k - old_log_prob.unsqueeze(-1))
    policy_loss_1 = advantages_k * ratio
    policy_loss_2 = advantages_k * th.clamp(ratio, 1 - clip_range, 1 + clip_range)
    return -th.min(policy_loss_1, policy_loss_2).sum(-1).mean(), ratio


def a2c_surrogate(log_prob_k: th.Tensor, advantages_k: th.Tensor) -> th.Tensor:
    """
    A2C's policy-gradient loss, one per primitive with its own advantage, summed over primitives.

    :param log_prob_k: ``(B, K)`` isolated log-probs (or ``(B, 1)``: the joint one)
    :param advantages_k: ``(B, K)`` (or ``(B, 1)``)
    :return: the loss
    """
    return -(advantages_k * log_prob_k).sum(-1).mean()


def normalize_advantages(advantages_k: th.Tensor) -> th.Tensor:
    """
    Center each primitive's advantage, scale all by one shared factor: the std of the total advantage.
    A rarely active primitive keeps a small advantage, and the normalised totals equal SB3's normalised advantage.

    :param advantages_k: ``(B, K)``
    :return: ``(B, K)``
    """
    total = advantages_k.sum(-1)
    return (advantages_k - advantages_k.mean(0, keepdim=True)) / (total.std() + 1e-8)
