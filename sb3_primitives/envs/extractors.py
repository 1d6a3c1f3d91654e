"""Features extractor for the MiniGrid Dict observation (paper appendix C, "Encoder Architecture").

- image ``(3, V, V)`` (raw minigrid codes, see :class:`~sb3_primitives.envs.minigrid.ChannelsFirstImageWrapper`):
  three ``2x2`` convolutions with 16, 16, 32 channels and ReLU, flattened. SB3's ``NatureCNN`` cannot take it
  (its first kernel is 8 > 5 or 7).
- mission ids ``(L,)``: an embedding (128, unit-Gaussian init) and a GRU (128) written from ``nn.Linear`` layers
  and elementwise ops, because ``nn.GRU`` / ``nn.GRUCell`` have no ``vmap`` batching rule and the ensemble runs K
  copies of this module with ``torch.func.stack_module_state`` + ``functional_call`` + ``vmap``. A padded token
  (id 0) keeps the hidden state, so the encoding ignores the padding (appendix C).
- direction: one-hot of the 4 headings (SB3's ``preprocess_obs`` one-hots the ``Discrete(4)``; a raw index is
  one-hotted here).

The paper's "observation-rnn", a GRU over time, is not part of this module (the extractor sees a single step): the
recurrent policies (:mod:`sb3_primitives.recurrent`) run one after it on the first ``recurrent_features_dim`` features
(image and direction) and concatenate the mission encoding after it, as the paper's observation and goal encoders.
Everything in ``forward`` is free of data-dependent Python control flow.
"""

from __future__ import annotations

import math

import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from sb3_primitives.checks import OptionError, check_int, check_int_list


class LinearGRU(nn.Module):
    """
    A GRU over a token sequence built from ``nn.Linear`` layers (PyTorch's ``nn.GRU`` equations), vmap-safe.

    Steps whose mask is False leave the hidden state unchanged.

    :param input_size: size of each input vector
    :param hidden_size: size of the hidden state
    """

    def __init__(self, input_size: int, hidden_size: int) -> None:
        super().__init__()
        input_size = check_int("input_size", input_size, minimum=1)
        self.hidden_size = hidden_size = check_int("hidden_size", hidden_size, minimum=1)
        self.input_to_hidden = nn.Linear(input_size, 3 * hidden_size)
        self.hidden_to_hidden = nn.Linear(hidden_size, 3 * hidden_size)
        # appendix C: GRU weights and biases ~ U(-sqrt(k), sqrt(k)), k = 1 / hidden_size (also nn.GRU's default)
        bound = 1.0 / math.sqrt(hidden_size)
        for param in self.parameters():
            nn.init.uniform_(param, -bound, bound)

    def forward(self, inputs: th.Tensor, mask: th.Tensor) -> th.Tensor:
        """
        :param inputs: ``(B, L, input_size)``
        :param mask: ``(B, L)`` bool, True for real tokens
        :return: the last hidden state, ``(B, hidden_size)``
        """
        # All steps at once, unbound once: slicing gates_x[:, t] in the loop would make each slice's backward allocate
        # and zero-fill a full-size gradient (measured: 55 % of the K=4 MiniGrid training time); unbind's is one stack.
        steps = self.input_to_hidden(inputs).unbind(1)
        hidden = inputs.new_zeros(inputs.shape[0], self.hidden_size)
        for t, gates_x in enumerate(steps):
            x_r, x_z, x_n = gates_x.chunk(3, dim=-1)
            h_r, h_z, h_n = self.hidden_to_hidden(hidden).chunk(3, dim=-1)
            reset = th.sigmoid(x_r + h_r)
            update = th.sigmoid(x_z + h_z)
            new = th.tanh(x_n + reset * h_n)
            candidate = (1.0 - update) * new + update * hidden
            hidden = th.where(mask[:, t, None], candidate, hidden)
        return hidden


class MiniGridFeaturesExtractor(BaseFeaturesExtractor):
    """
    CNN (image) + embedding/GRU (mission) + one-hot (direction) for the paper's MiniGrid observations.

    Use with ``MultiInputPolicy`` and ``policy_kwargs=dict(features_extractor_class=MiniGridFeaturesExtractor)``.

    :param observation_space: Dict with ``"image"`` (Box ``(3, V, V)``), ``"mission"`` (Box ``(L,)`` of ids, 0 =
        padding; its ``high`` gives the vocabulary size) and optionally ``"direction"`` (``Discrete(4)``)
    :param cnn_channels: output channels of the three ``2x2`` convolutions (paper: 16, 16, 32)
    :param embedding_dim: word embedding size (paper: 128)
    :param gru_hidden: mission GRU hidden size (paper: 128)
    """

    directions: th.Tensor  # buffer, arange(4)

    def __init__(
        self,
        observation_space: spaces.Dict,
        cnn_channels: tuple[int, ...] = (16, 16, 32),
        embedding_dim: int = 128,
        gru_hidden: int = 128,
    ) -> None:
        if not isinstance(observation_space, spaces.Dict):
            raise TypeError(f"observation_space must be a spaces.Dict, got {type(observation_space).__name__}")
        for key in ("image", "mission"):
            if key not in observation_space.spaces:
                raise ValueError(f"observation_space needs an {key!r} entry (use make_minigrid_env or a Primitives-* id)")
        image_space, mission_space = observation_space["image"], observation_space["mission"]
        if not isinstance(image_space, spaces.Box) or len(image_space.shape) != 3 or image_space.shape[0] != 3:
            raise ValueError(
                f"observation_space['image'] must be a channels-first (3, V, V) Box (ChannelsFirstImageWrapper), "
                f"got {image_space}"
            )
        if not isinstance(mission_space, spaces.Box) or len(mission_space.shape) != 1:
            raise ValueError(
                f"observation_space['mission'] must be a 1-D Box of ids (MissionTokenWrapper), got {mission_space}"
            )
        cnn_channels = tuple(check_int_list("cnn_channels", cnn_channels, minimum=1))
        if len(cnn_channels) == 0:
            raise OptionError("cnn_channels must be a non-empty list of integers >= 1, got []")
        side = image_space.shape[1]
        if side - len(cnn_channels) < 1 or image_space.shape[2] - len(cnn_channels) < 1:
            raise ValueError(f"image of side {side} is too small for {len(cnn_channels)} 2x2 convolutions")
        embedding_dim = check_int("embedding_dim", embedding_dim, minimum=1)
        gru_hidden = check_int("gru_hidden", gru_hidden, minimum=1)
        has_direction = "direction" in observation_space.spaces
        direction_space = observation_space.spaces.get("direction")
        if has_direction and not (isinstance(direction_space, spaces.Discrete) and direction_space.n == 4):
            raise ValueError(f"observation_space['direction'] must be Discrete(4), got {direction_space}")

        layers: list[nn.Module] = []
        in_ch = 3
        for out_ch in cnn_channels:
            layers += [nn.Conv2d(in_ch, int(out_ch), kernel_size=2), nn.ReLU()]
            in_ch = int(out_ch)
        layers.append(nn.Flatten())
        cnn = nn.Sequential(*layers)
        with th.no_grad():
            n_flat = cnn(th.zeros(1, *image_space.shape)).shape[1]
        vocab_size = int(mission_space.high.max()) + 1
        super().__init__(observation_space, features_dim=n_flat + 4 * has_direction + gru_hidden)

        self.has_direction = has_direction
        # features [image, direction | mission]: a recurrent policy's cell reads the first part (appendix C)
        self.recurrent_features_dim = n_flat + 4 * has_direction
        self.cnn = cnn
        self.embedding = nn.Embedding(vocab_size, embedding_dim)  # N(0, 1) init (appendix "Implementation details")
        self.gru = LinearGRU(embedding_dim, gru_hidden)
        self.register_buffer("directions", th.arange(4), persistent=False)

    def forward(self, observations: dict[str, th.Tensor]) -> th.Tensor:
        image = self.cnn(observations["image"].float())
        tokens = observations["mission"]
        tokens = (tokens.round() if tokens.is_floating_point() else tokens).long()  # SB3 hands the Box ids as floats
        mission = self.gru(self.embedding(tokens), tokens != 0)
        parts = [image, mission]
        if self.has_direction:
            direction = observations["direction"]
            if direction.dim() >= 2 and direction.shape[-1] == 4:  # SB3's one-hot: (B, 4), or (B, 1, 4) from its buffer
                direction = direction.reshape(direction.shape[0], 4).float()
            else:  # raw heading index, (B,) or (B, 1)
                direction = (direction.reshape(-1, 1).long() == self.directions).float()
            parts.insert(1, direction)
        return th.cat(parts, dim=1)
