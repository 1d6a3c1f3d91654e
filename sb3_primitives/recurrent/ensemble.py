"""Recurrent primitives: each primitive owns a GRU (or LSTM) cell after its features extractor (paper appendix C-F,
the "observation-rnn"); the K cells are stacked on a leading axis and run batched (docs/DESIGN.md §5)."""

import math
from collections.abc import Callable
from typing import Any

import torch as th
from torch import nn

from sb3_primitives.ensemble import PrimitiveAxis, PrimitiveEnsemble, RecurrentState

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
        gates_x = th.baddbmm(self.bias_ih.unsqueeze(1), inputs.reshape(n, s * t, f), self.weight_ih)
        # unbound once (a slice per step would make each step's backward zero-fill a full-size gradient)
        steps = gates_x.view(n, s, t, -1).unbind(2)
        keeps = (1.0 - episode_starts).unbind(1)
        hidden, cell = state
        outputs = []
        for x_t, keep in zip(steps, keeps, strict=True):
            keep = keep.view(1, s, 1)
            hidden = hidden * keep
            gates_h = th.baddbmm(self.bias_hh.unsqueeze(1), hidden, self.weight_hh)
            if self.rnn_type == "gru":
                x_r, x_z, x_n = x_t.chunk(3, dim=-1)
                h_r, h_z, h_n = gates_h.chunk(3, dim=-1)
                reset = th.sigmoid(x_r + h_r)
                update = th.sigmoid(x_z + h_z)
                new = th.tanh(x_n + reset * h_n)
                hidden = new + update * (hidden - new)  # (1 - u) * n + u * h
            else:
                cell = cell * keep
                i, f_, g, o = (x_t + gates_h).chunk(4, dim=-1)
                cell = th.sigmoid(f_) * cell + th.sigmoid(i) * th.tanh(g)
                hidden = th.sigmoid(o) * th.tanh(cell)
            outputs.append(hidden)
        return th.stack(outputs, dim=2), (hidden, cell)

    def extra_repr(self) -> str:
        return f"n={self.n}, input_size={self.input_size}, hidden_size={self.hidden_size}, rnn_type={self.rnn_type!r}"


class RecurrentPrimitiveEnsemble(PrimitiveEnsemble):
    """
    :class:`~sb3_primitives.ensemble.PrimitiveEnsemble` with a recurrent cell per extractor instance between the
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
