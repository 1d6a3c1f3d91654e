"""Features extractor for the MiniGrid Dict observation (paper appendix C, "Encoder Architecture").

- image ``(3, V, V)`` (raw minigrid codes, see :class:`~sb3_primitives.envs.minigrid.ChannelsFirstImageWrapper`):
  three ``2x2`` convolutions with 16, 16, 32 channels and ReLU, flattened. SB3's ``NatureCNN`` cannot take it
  (its first kernel is 8 > 5 or 7).
- mission ids ``(L,)``: an embedding (128, unit-Gaussian init) and a GRU (128) written from ``nn.Linear`` layers
  and elementwise ops, because ``nn.GRU`` / ``nn.GRUCell`` have no ``vmap`` batching rule and the ensemble runs K
  copies of this module with ``torch.func.stack_module_state`` + ``functional_call`` + ``vmap``. A padded token
  (id 0) keeps the hidden state, so the encoding ignores the padding (appendix C). The mission is constant in an
  episode and a batch holds few distinct ones: each distinct mission is encoded once, up to its batch's last real
  token, and gathered (``deduplicate_missions``; the same features, and gradients up to summation order).
- direction: one-hot of the 4 headings (SB3's ``preprocess_obs`` one-hots the ``Discrete(4)``; a raw index is
  one-hotted here).

The paper's "observation-rnn", a GRU over time, is not part of this module (the extractor sees a single step): the
recurrent policies (:mod:`sb3_primitives.recurrent`) run one after it on the first ``recurrent_features_dim`` features
(image and direction) and concatenate the mission encoding after it, as the paper's observation and goal encoders.
Everything in ``forward`` is free of data-dependent Python control flow.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn
from torch.nn import functional as F

from sb3_primitives.common.checks import OptionError, check_bool, check_int, check_int_list


def _is_batched(tensor: th.Tensor) -> bool:
    """:return: whether ``tensor`` varies along a ``torch.func.vmap`` axis (inside the vmapped function)."""
    return bool(th._C._functorch.is_batchedtensor(tensor))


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
        hidden = inputs.new_zeros(inputs.shape[0], self.hidden_size)
        return self.scan(self.input_to_hidden(inputs).unbind(1), mask, self.hidden_to_hidden, hidden)

    @staticmethod
    def scan(
        steps: Sequence[th.Tensor], mask: th.Tensor, hidden_to_hidden: Callable[[th.Tensor], th.Tensor], hidden: th.Tensor
    ) -> th.Tensor:
        """
        The GRU recurrence from the input gates of every step (PyTorch's ``nn.GRU`` equations).

        :param steps: per step, the input gates ``[x_r, x_z, x_n]`` ``(..., B, 3 * hidden_size)``
        :param mask: ``(B, L)`` bool, True for real tokens (a False step keeps the state)
        :param hidden_to_hidden: the hidden state's gates ``(..., B, 3 * hidden_size)`` from the state
        :param hidden: the initial state ``(..., B, hidden_size)``
        :return: the last state
        """
        for t, gates_x in enumerate(steps):
            x_r, x_z, x_n = gates_x.chunk(3, dim=-1)
            h_r, h_z, h_n = hidden_to_hidden(hidden).chunk(3, dim=-1)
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
    :param deduplicate_missions: encode each distinct mission of a batch once and gather (True), or every row
        (False); the features are the same
    :param cache_missions: without gradients (rollouts, ``predict``), keep each mission's encoding until the encoder's
        parameters change (with ``deduplicate_missions``); the features are the same
    """

    directions: th.Tensor  # buffer, arange(4)

    def __init__(
        self,
        observation_space: spaces.Dict,
        cnn_channels: tuple[int, ...] = (16, 16, 32),
        embedding_dim: int = 128,
        gru_hidden: int = 128,
        deduplicate_missions: bool = True,
        cache_missions: bool = True,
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
        deduplicate_missions = check_bool("deduplicate_missions", deduplicate_missions)
        cache_missions = check_bool("cache_missions", cache_missions)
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
        self.deduplicate_missions = deduplicate_missions
        # without gradients, a mission's encoding is kept while the encoder's parameters are unchanged (_cached)
        self.cache_missions = deduplicate_missions and cache_missions
        self._cache: dict[bytes, th.Tensor] = {}
        self._cache_version: tuple = ()
        # features [image, direction | mission]: a recurrent policy's cell reads the first part (appendix C)
        self.recurrent_features_dim = n_flat + 4 * has_direction
        self.cnn = cnn
        self.embedding = nn.Embedding(vocab_size, embedding_dim)  # N(0, 1) init (appendix "Implementation details")
        self.gru = LinearGRU(embedding_dim, gru_hidden)
        self.register_buffer("directions", th.arange(4), persistent=False)
        self._mission_parameters = ["embedding.weight", *(f"gru.{name}" for name, _ in self.gru.named_parameters())]

    def forward(self, observations: dict[str, th.Tensor]) -> th.Tensor:
        image = self.cnn(observations["image"].float())
        tokens, inverse, keys = self._missions(observations)
        gru = self.gru
        mission = self._cached(
            tokens, keys, lambda ids: gru(self.embedding(ids), ids != 0), [self.embedding.weight, *gru.parameters()]
        )
        parts = [image, mission if inverse is None else mission[inverse]]
        if self.has_direction:
            parts.insert(1, self._direction(observations, self.directions))
        return th.cat(parts, dim=1)

    def stacked_forward(
        self, params: dict[str, th.Tensor], buffers: dict[str, th.Tensor], observations: dict[str, th.Tensor]
    ) -> th.Tensor:
        """
        ``n`` copies at once from their stacked parameters (:class:`~sb3_primitives.common.ensemble.StackedExtractor` calls
        it instead of ``vmap``): the convolutions as one convolution with ``n`` times the channels (the first) and
        grouped ones (``groups=n``) after it, the GRU as batched matmuls. The same features as ``forward`` per copy.

        :param params: this module's parameters by name, each with a leading axis of size ``n``
        :param buffers: its buffers, the same way
        :param observations: the preprocessed batch, shared by the copies
        :return: ``(n, B, features_dim)``
        """
        n = params["embedding.weight"].shape[0]
        image, groups = observations["image"].float(), 1
        for name, layer in self.cnn.named_children():
            if isinstance(layer, nn.Conv2d):  # copy i's channels are [i * C, (i + 1) * C)
                weight, bias = params[f"cnn.{name}.weight"], params[f"cnn.{name}.bias"]
                image = F.conv2d(image, weight.flatten(0, 1), bias.flatten(), groups=groups)
                groups = n
            elif isinstance(layer, nn.ReLU):
                image = F.relu(image)
        batch = image.shape[0]
        per_copy = image.shape[1] // n * image.shape[2] * image.shape[3]
        parts = [image.reshape(batch, n, per_copy).transpose(0, 1)]  # (n, B, C * h * w), as nn.Flatten per copy
        tokens, inverse, keys = self._missions(observations)
        # every vocabulary entry's input gates once, gathered per token: (n, V, 3H) -> (n, U, L, 3H)
        weight_ih, bias_ih = params["gru.input_to_hidden.weight"], params["gru.input_to_hidden.bias"]
        weight_hh, bias_hh = params["gru.hidden_to_hidden.weight"].transpose(1, 2), params["gru.hidden_to_hidden.bias"]

        def encode(ids: th.Tensor) -> th.Tensor:
            table = th.baddbmm(bias_ih.unsqueeze(1), params["embedding.weight"], weight_ih.transpose(1, 2))
            return LinearGRU.scan(
                table[:, ids].unbind(2),
                ids != 0,
                lambda hidden: th.baddbmm(bias_hh.unsqueeze(1), hidden, weight_hh),
                table.new_zeros(n, ids.shape[0], self.gru.hidden_size),
            )

        mission = self._cached(tokens, keys, encode, [params[name] for name in self._mission_parameters])
        if self.has_direction:
            parts.append(self._direction(observations, buffers["directions"][0]).expand(n, -1, -1))
        parts.append(mission if inverse is None else mission[:, inverse])
        return th.cat(parts, dim=-1)

    def _missions(self, observations: dict[str, th.Tensor]) -> tuple[th.Tensor, th.Tensor | None, list | None]:
        """
        :return: the mission ids to encode ``(U, L')``; when deduplicated, each row's index among them ``(B,)`` and a
            key per distinct mission (independent of the padding), else None and None
        """
        tokens = observations["mission"]
        tokens = (tokens.round() if tokens.is_floating_point() else tokens).long()  # SB3 hands the Box ids as floats
        # Tokens that vary along a vmap axis cannot be deduplicated (data-dependent shapes): encode every row.
        if not self.deduplicate_missions or _is_batched(tokens) or tokens.shape[0] == 0:
            return tokens, None, None
        base, length = self.embedding.num_embeddings, tokens.shape[1]
        if length * math.log2(base) < 62:  # each row as one integer in base V: a 1-D unique (25x faster than dim=0's)
            powers = base ** th.arange(length, device=tokens.device)
            packed, inverse = th.unique(tokens @ powers, return_inverse=True)
            unique, keys = packed[:, None] // powers % base, packed.tolist()
        else:
            unique, inverse = th.unique(tokens, dim=0, return_inverse=True)
            keys = [np.trim_zeros(row, "b").tobytes() for row in unique.cpu().numpy()]
        used = (unique != 0).any(dim=0).nonzero()
        length = int(used[-1]) + 1 if len(used) else 0  # trailing padding leaves every state unchanged: not run
        return unique[:, :length], inverse, keys

    def _cached(
        self,
        tokens: th.Tensor,
        keys: list | None,
        encode: Callable[[th.Tensor], th.Tensor],
        parameters: list[th.Tensor],
    ) -> th.Tensor:
        """
        Encode the distinct missions ``tokens`` ``(U, L)``; without gradients (rollouts, ``predict``) each mission's
        encoding is kept until a parameter of the encoder changes (``cache_missions``), so that a mission is encoded
        once per episode rather than once per step.

        :param tokens: distinct missions (from :meth:`_missions`)
        :param keys: their keys (from :meth:`_missions`), None when not deduplicated
        :param encode: ``(M, L) -> (..., M, gru_hidden)``
        :param parameters: the tensors the encoding depends on (their identity, storage and in-place version key the cache)
        :return: ``(..., U, gru_hidden)``
        """
        if keys is None or not self.cache_missions or th.is_grad_enabled():
            return encode(tokens)
        version = tuple((id(p), p.data_ptr(), p._version, p.device) for p in parameters)
        if version != self._cache_version or len(self._cache) > 4096:
            self._cache, self._cache_version = {}, version
        missing = [i for i, key in enumerate(keys) if key not in self._cache]
        if missing:
            encoded = encode(tokens[missing])
            for j, i in enumerate(missing):
                self._cache[keys[i]] = encoded[..., j, :]
        return th.stack([self._cache[key] for key in keys], dim=-2)

    @staticmethod
    def _direction(observations: dict[str, th.Tensor], directions: th.Tensor) -> th.Tensor:
        """:return: the heading's one-hot ``(B, 4)``."""
        direction = observations["direction"]
        if direction.dim() >= 2 and direction.shape[-1] == 4:  # SB3's one-hot: (B, 4), or (B, 1, 4) from its buffer
            return direction.reshape(direction.shape[0], 4).float()
        return (direction.reshape(-1, 1).long() == directions).float()  # raw heading index, (B,) or (B, 1)
