"""Recurrent primitives: each primitive owns a GRU (or LSTM) cell after its features extractor (paper appendix C-F,
the "observation-rnn"); the K cells are stacked on a leading axis and run batched (docs/DESIGN.md §5)."""

import math
from collections.abc import Callable
from typing import Any

import torch as th
from torch import nn

from sb3_primitives.common.ensemble import PrimitiveAxis, PrimitiveEnsemble, RecurrentState

RNN_TYPES = ("gru", "lstm")


class BatchedRNNCell(nn.Module):
    """
    ``n`` independent GRU / LSTM cells (PyTorch's ``nn.GRUCell`` / ``nn.LSTMCell`` equations) applied in one call.

    Inputs of every step are projected at once (one ``baddbmm``); the loop over time runs only the hidden-to-hidden
    product and the gates. A state is reset to zero before a step that starts an episode (sb3-contrib's rule).

    :param n: Number of stacked cells
    :param input_size: Input size of each cell
    :param hidden_size: Hidden size H
    :param rnn_type: ``"gru"`` or ``"lstm"``
    """

    def __init__(self, n: int, input_size: int, hidden_size: int, rnn_type: str = "gru") -> None:
        super().__init__()
        self.n, self.input_size, self.hidden_size, self.rnn_type = n, input_size, hidden_size, rnn_type
        gates = 3 if rnn_type == "gru" else 4
        self.weight_ih = nn.Parameter(th.empty(n, input_size, gates * hidden_size))
        self.weight_hh = nn.Parameter(th.empty(n, hidden_size, gates * hidden_size))
        self.bias_ih = nn.Parameter(th.empty(n, gates * hidden_size))
        self.bias_hh = nn.Parameter(th.empty(n, gates * hidden_size))
        self.reset_parameters()

    def reset_parameters(self) -> None:
        """U(-sqrt(k), sqrt(k)), k = 1 / hidden_size: the paper's GRU initialisation (appendix B), PyTorch's default."""
        bound = 1.0 / math.sqrt(self.hidden_size)
        for param in self.parameters():
            nn.init.uniform_(param, -bound, bound)

    def forward(self, inputs: th.Tensor, state: RecurrentState, episode_starts: th.Tensor) -> tuple[th.Tensor, RecurrentState]:
        """
        :param inputs: ``(n, S, T, input_size)``: S sequences of T steps (S envs and T = 1 during rollouts)
        :param state: ``(h, c)``, each ``(n, S, H)``, before the first step (``c`` is carried unchanged by a GRU)
        :param episode_starts: ``(S, T)``, 1.0 where a step starts an episode
        :return: the hidden states of every step ``(n, S, T, H)`` and the last state
        """
        n, s, t, f = inputs.shape
        gates_x = th.baddbmm(self.bias_ih.unsqueeze(1), inputs.reshape(n, s * t, f), self.weight_ih).view(n, s, t, -1)
        keeps = (1.0 - episode_starts).to(gates_x.dtype)
        outputs, hidden, cell = _Recurrence.apply(
            gates_x, state[0], state[1], self.weight_hh, self.bias_hh, keeps, self.rnn_type == "gru"
        )
        return outputs, (hidden, cell)

    def extra_repr(self) -> str:
        return f"n={self.n}, input_size={self.input_size}, hidden_size={self.hidden_size}, rnn_type={self.rnn_type!r}"


class _Recurrence(th.autograd.Function):
    """
    The time loop of :class:`BatchedRNNCell` with a hand-written backward. Autograd through a per-step
    ``h @ W_hh`` computes and accumulates a full ``(n, H, G * H)`` weight gradient at every step (measured: half of
    the training time of 4 LSTM primitives on MiniGrid); here the backward loop only propagates ``dh`` / ``dc`` and
    the weight gradient is one batched product over all steps. Equations: PyTorch's ``GRUCell`` / ``LSTMCell``
    (tests/test_recurrent.py compares values and gradients with them).
    """

    @staticmethod
    def forward(
        ctx: Any,
        gates_x: th.Tensor,  # (n, S, T, G * H): input projections with their bias
        h0: th.Tensor,
        c0: th.Tensor,
        weight_hh: th.Tensor,
        bias_hh: th.Tensor,
        keeps: th.Tensor,  # (S, T): 0.0 where a step starts an episode (the state is zeroed before it)
        is_gru: bool,
    ) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        s = gates_x.shape[1]
        hidden_size = h0.shape[-1]
        hidden, cell = h0, c0
        previous: list[Any] = []  # per step: h (GRU) or (h, c) (LSTM) after the episode-start reset
        activations: list[tuple[th.Tensor, ...]] = []
        outputs = []
        for x_t, keep in zip(gates_x.unbind(2), keeps.unbind(1), strict=True):
            keep = keep.view(1, s, 1)
            hidden = hidden * keep
            gates_h = th.baddbmm(bias_hh.unsqueeze(1), hidden, weight_hh)
            if is_gru:
                reset_update = th.sigmoid(x_t[..., : 2 * hidden_size] + gates_h[..., : 2 * hidden_size])
                reset, update = reset_update.split(hidden_size, dim=-1)
                h_n = gates_h[..., 2 * hidden_size :]
                new = th.tanh(x_t[..., 2 * hidden_size :] + reset * h_n)
                previous.append(hidden)
                activations.append((reset, update, new, h_n))
                hidden = new + update * (hidden - new)  # (1 - u) * n + u * h
            else:
                cell = cell * keep
                gates = x_t + gates_h
                ifo = th.sigmoid(th.cat([gates[..., : 2 * hidden_size], gates[..., 3 * hidden_size :]], dim=-1))
                i, f, o = ifo.split(hidden_size, dim=-1)
                g = th.tanh(gates[..., 2 * hidden_size : 3 * hidden_size])
                previous.append((hidden, cell))
                cell = f * cell + i * g
                tanh_cell = th.tanh(cell)
                activations.append((i, f, g, o, tanh_cell))
                hidden = o * tanh_cell
            outputs.append(hidden)
        ctx.is_gru, ctx.previous, ctx.activations = is_gru, previous, activations
        ctx.save_for_backward(weight_hh, keeps)
        return th.stack(outputs, dim=2), hidden, cell

    @staticmethod
    def backward(ctx: Any, d_outputs: th.Tensor, d_hidden: th.Tensor, d_cell: th.Tensor) -> tuple[Any, ...]:
        weight_hh, keeps = ctx.saved_tensors
        weight_t = weight_hh.transpose(1, 2)
        n, s, t, hidden_size = d_outputs.shape
        dh, dc = d_hidden.clone(), d_cell.clone()
        d_outs = d_outputs.unbind(2)
        d_gates_x, d_gates_h, h_previous = [], [], []
        for step in reversed(range(t)):
            keep = keeps[:, step].view(1, s, 1)
            dh = dh + d_outs[step]
            if ctx.is_gru:
                reset, update, new, h_n = ctx.activations[step]
                h_prev = ctx.previous[step]
                d_new = dh * (1.0 - update) * (1.0 - new * new)  # through tanh
                d_update = dh * (h_prev - new) * update * (1.0 - update)
                d_reset = d_new * h_n * reset * (1.0 - reset)
                d_gates_x.append(th.cat([d_reset, d_update, d_new], dim=-1))
                d_h_side = th.cat([d_reset, d_update, d_new * reset], dim=-1)
                dh_prev = dh * update + th.bmm(d_h_side, weight_t)
            else:
                i, f, g, o, tanh_cell = ctx.activations[step]
                h_prev, c_prev = ctx.previous[step]
                dc = dc + dh * o * (1.0 - tanh_cell * tanh_cell)
                d_i, d_f, d_g = dc * g * i * (1.0 - i), dc * c_prev * f * (1.0 - f), dc * i * (1.0 - g * g)
                d_h_side = th.cat([d_i, d_f, d_g, dh * tanh_cell * o * (1.0 - o)], dim=-1)
                d_gates_x.append(d_h_side)
                dh_prev = th.bmm(d_h_side, weight_t)
                dc = dc * f * keep
            d_gates_h.append(d_h_side)
            h_previous.append(h_prev)
            dh = dh_prev * keep
        d_gates_x.reverse()
        d_gates_h.reverse()
        h_previous.reverse()
        d_h_all = th.stack(d_gates_h, dim=2).reshape(n, s * t, -1)
        d_weight_hh = th.bmm(th.stack(h_previous, dim=2).reshape(n, s * t, hidden_size).transpose(1, 2), d_h_all)
        d_bias_hh = d_h_all.sum(1)
        return th.stack(d_gates_x, dim=2), dh, dc, d_weight_hh, d_bias_hh, None, None


class RecurrentPrimitiveEnsemble(PrimitiveEnsemble):
    """
    :class:`~sb3_primitives.common.ensemble.PrimitiveEnsemble` with a recurrent cell per extractor instance between the
    extractor and the trunks: ``features -> [cell(features[:R]), features[R:]] -> trunks``, where ``R`` is the
    extractor's ``recurrent_features_dim`` (all features when it has none; the MiniGrid extractor routes the image
    through the cell and concatenates the mission encoding after it, as the paper's observation-rnn and goal encoder).

    The cells' states are ``(h, c)``, each ``(n_cells, n_envs, H)`` with ``n_cells`` the number of extractor instances
    (K, 2K without a shared pi / vf extractor, 1 or 2 with a shared trunk); they belong to the primitives like the
    extractor (same :class:`PrimitiveAxis`).

    :param rnn_type: ``"gru"`` (the paper) or ``"lstm"``
    :param rnn_hidden_size: H (the paper: 128)
    :param kwargs: :class:`PrimitiveEnsemble`'s arguments
    """

    def __init__(
        self, make_extractor: Callable[[], nn.Module], rnn_type: str = "gru", rnn_hidden_size: int = 128, **kwargs: Any
    ):
        self.rnn_type, self.rnn_hidden_size = rnn_type, rnn_hidden_size  # read by _build_memory (plain attributes)
        super().__init__(make_extractor, **kwargs)

    def _build_memory(self, features_dim: int, axis: PrimitiveAxis | None) -> int:
        template = self.extractor.template
        recurrent_dim = int(getattr(template, "recurrent_features_dim", features_dim))
        if not 0 < recurrent_dim <= features_dim:
            raise ValueError(
                f"{type(template).__name__}.recurrent_features_dim must be in [1, {features_dim}], got {recurrent_dim}"
            )
        self.recurrent_features_dim = recurrent_dim
        self.memory = self._add(
            "memory", BatchedRNNCell(self.extractor.n, recurrent_dim, self.rnn_hidden_size, self.rnn_type), axis
        )
        return self.rnn_hidden_size + features_dim - recurrent_dim

    @property
    def n_cells(self) -> int:
        return self.memory.n

    def initial_state(self, n_envs: int, device: th.device | str | None = None) -> RecurrentState:
        """:return: zero states ``(h, c)``, each ``(n_cells, n_envs, H)``."""
        device = self.memory.bias_ih.device if device is None else device
        shape = (self.n_cells, n_envs, self.rnn_hidden_size)
        return th.zeros(shape, device=device), th.zeros(shape, device=device)

    def _memory(
        self, features: th.Tensor, states: RecurrentState | None, episode_starts: th.Tensor | None, mask: th.Tensor | None
    ) -> tuple[th.Tensor, RecurrentState | None]:
        if states is None or episode_starts is None:
            raise ValueError(
                "a recurrent ensemble needs its states and episode_starts (RecurrentInfoBottleneckEnsemblePolicy)"
            )
        n, r = self.n_cells, self.recurrent_features_dim
        if features.dim() == 2:  # a stateless extractor: one evaluation for every cell
            features = features.unsqueeze(0).expand(n, -1, -1)
        recurrent, bypass = features[..., :r], features[..., r:]
        if mask is None:  # one step per env
            hidden, new_states = self.memory(recurrent.unsqueeze(2), states, episode_starts.view(-1, 1).float())
            out = hidden[:, :, 0]
        else:  # a minibatch of padded sequences: scatter the steps into the padding, run, gather them back
            n_seq = states[0].shape[1]
            rows = mask.nonzero().squeeze(1)
            padded = recurrent.new_zeros(n, mask.shape[0], r).index_copy(1, rows, recurrent)
            hidden, new_states = self.memory(padded.view(n, n_seq, -1, r), states, episode_starts.view(n_seq, -1).float())
            out = hidden.reshape(n, mask.shape[0], -1).index_select(1, rows)
        if bypass.shape[-1] > 0:
            out = th.cat([out, bypass], dim=-1)
        return out, new_states
