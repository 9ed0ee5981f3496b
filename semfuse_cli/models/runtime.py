"""onnxruntime sessions: thread counts, execution providers and tensor metadata.

CPU is the default. CUDA, TensorRT and OpenVINO are used only when the user asks for them and
the installed onnxruntime build has them (``onnxruntime.get_available_providers()``); asking
for one that is missing is a :class:`ProviderError`, or a logged warning and a fall-back to the
next provider when ``RuntimeConfig.missing_provider == "fallback"``.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from semfuse_cli.models.errors import InferenceError, ProviderError

_LOG = logging.getLogger(__name__)

#: Short provider names accepted in configs, mapped to onnxruntime's names.
PROVIDER_ALIASES: Mapping[str, str] = {
    "cpu": "CPUExecutionProvider",
    "cuda": "CUDAExecutionProvider",
    "tensorrt": "TensorrtExecutionProvider",
    "openvino": "OpenVINOExecutionProvider",
}

_OPT_LEVELS = ("disable", "basic", "extended", "all")

#: onnxruntime's element type names (``NodeArg.type``) as numpy dtypes.
_ORT_DTYPES: Mapping[str, type[np.generic]] = {
    "tensor(float)": np.float32,
    "tensor(float16)": np.float16,
    "tensor(double)": np.float64,
    "tensor(uint8)": np.uint8,
    "tensor(int8)": np.int8,
    "tensor(int32)": np.int32,
    "tensor(int64)": np.int64,
    "tensor(bool)": np.bool_,
}


@dataclass(frozen=True, slots=True)
class RuntimeConfig:
    """How onnxruntime runs every model of a run.

    Attributes:
        providers: execution providers in order of preference, short (``cpu``, ``cuda``,
            ``tensorrt``, ``openvino``) or onnxruntime names; CPU is always appended last.
        provider_options: per-provider option dicts, keyed like ``providers``
            (e.g. ``{"cuda": {"device_id": "0"}}``).
        intra_op_num_threads: threads inside one operator; 0 lets onnxruntime choose.
        inter_op_num_threads: threads across operators; 0 lets onnxruntime choose.
        graph_optimization_level: ``disable``, ``basic``, ``extended`` or ``all``.
        missing_provider: ``error`` raises when an asked-for provider is not installed,
            ``fallback`` logs a warning and uses the next one.
    """

    providers: tuple[str, ...] = ("cpu",)
    provider_options: Mapping[str, Mapping[str, str]] = field(default_factory=dict)
    intra_op_num_threads: int = 0
    inter_op_num_threads: int = 0
    graph_optimization_level: str = "all"
    missing_provider: Literal["error", "fallback"] = "error"


@dataclass(frozen=True, slots=True)
class TensorInfo:
    """Name, shape and element type of one graph input or output.

    ``shape`` has an ``int`` for each static dimension and ``None`` for a dynamic one;
    ``dtype`` is onnxruntime's type string (``tensor(float)``).
    """

    name: str
    shape: tuple[int | None, ...]
    dtype: str

    @property
    def numpy_dtype(self) -> np.dtype[Any]:
        """The numpy dtype of the element type; float32 for types numpy has no name for."""
        return np.dtype(_ORT_DTYPES.get(self.dtype, np.float32))


def resolve_providers(config: RuntimeConfig, available: Sequence[str]) -> list[str]:
    """The onnxruntime provider names to use, in order, always ending with CPU.

    Raises:
        ProviderError: a provider is unknown, or is missing and ``missing_provider`` is
            ``error``.
    """
    chosen: list[str] = []
    for asked in config.providers:
        name = PROVIDER_ALIASES.get(asked.lower(), asked)
        if name not in available:
            known = ", ".join(sorted(PROVIDER_ALIASES))
            hint = (
                f"Install the onnxruntime build that has it (onnxruntime-gpu for CUDA/TensorRT, "
                f"onnxruntime-openvino for OpenVINO), or ask for one of: {', '.join(available)}."
            )
            if name not in PROVIDER_ALIASES.values():
                raise ProviderError(
                    f"Unknown execution provider '{asked}'; short names are {known}, "
                    f"installed providers are {', '.join(available)}."
                )
            if config.missing_provider == "error":
                raise ProviderError(
                    f"Execution provider '{asked}' ({name}) is not available in this "
                    f"onnxruntime. {hint}"
                )
            _LOG.warning("execution provider %s is not available; falling back. %s", name, hint)
            continue
        if name not in chosen:
            chosen.append(name)
    cpu = PROVIDER_ALIASES["cpu"]
    if cpu not in chosen:
        chosen.append(cpu)
    return chosen


def _provider_options(config: RuntimeConfig, providers: Sequence[str]) -> list[dict[str, str]]:
    by_name = {
        PROVIDER_ALIASES.get(k.lower(), k): dict(v) for k, v in config.provider_options.items()
    }
    return [by_name.get(p, {}) for p in providers]


class Session(Protocol):
    """What a model needs of a runtime session (onnxruntime's or LiteRT's)."""

    path: Path
    providers: tuple[str, ...]
    inputs: tuple[TensorInfo, ...]
    outputs: tuple[TensorInfo, ...]

    def input(self, name: str | None) -> TensorInfo: ...

    def run(self, feeds: Mapping[str, NDArray[Any]]) -> dict[str, NDArray[Any]]: ...


class GraphSession:
    """What onnxruntime's and LiteRT's sessions share: picking an input, the run's error."""

    path: Path
    inputs: tuple[TensorInfo, ...]

    def input(self, name: str | None) -> TensorInfo:
        """The input called ``name``, or the only input when ``name`` is None.

        Raises:
            InferenceError: there is no such input, or several and no name was given.
        """
        names = [i.name for i in self.inputs]
        if name is None:
            if len(self.inputs) != 1:
                raise InferenceError(
                    f"{self.path} has {len(self.inputs)} inputs ({', '.join(names)}); "
                    "name the image input in the manifest as input.name."
                )
            return self.inputs[0]
        for info in self.inputs:
            if info.name == name:
                return info
        raise InferenceError(
            f"{self.path} has no input '{name}'; its inputs are {', '.join(names)}."
        )

    def _run_failed(
        self, runtime: str, feeds: Mapping[str, NDArray[Any]], err: Exception
    ) -> InferenceError:
        """The error of a run the runtime rejected, with the shapes given and expected."""
        shapes = ", ".join(f"{k} {v.shape} {v.dtype}" for k, v in feeds.items())
        expected = ", ".join(f"{i.name} {i.shape} {i.dtype}" for i in self.inputs)
        return InferenceError(
            f"{runtime} failed to run {self.path} on {shapes} (the graph expects {expected}): {err}"
        )


class OnnxSession(GraphSession):
    """One loaded ONNX graph: its inputs, outputs and a ``run`` on named arrays."""

    def __init__(self, onnx_path: Path, config: RuntimeConfig | None = None) -> None:
        """Load ``onnx_path`` with the providers and threads of ``config``.

        Raises:
            ProviderError: see :func:`resolve_providers`.
            InferenceError: onnxruntime cannot load the file.
        """
        import onnxruntime as ort

        config = config or RuntimeConfig()
        if config.graph_optimization_level not in _OPT_LEVELS:
            raise InferenceError(
                f"graph_optimization_level '{config.graph_optimization_level}' is not one of "
                f"{', '.join(_OPT_LEVELS)}."
            )
        providers = resolve_providers(config, ort.get_available_providers())
        options = ort.SessionOptions()
        options.intra_op_num_threads = config.intra_op_num_threads
        options.inter_op_num_threads = config.inter_op_num_threads
        options.log_severity_level = 3  # errors only: exporters leave harmless warnings
        options.graph_optimization_level = {
            "disable": ort.GraphOptimizationLevel.ORT_DISABLE_ALL,
            "basic": ort.GraphOptimizationLevel.ORT_ENABLE_BASIC,
            "extended": ort.GraphOptimizationLevel.ORT_ENABLE_EXTENDED,
            "all": ort.GraphOptimizationLevel.ORT_ENABLE_ALL,
        }[config.graph_optimization_level]
        try:
            self._session = ort.InferenceSession(
                str(onnx_path),
                sess_options=options,
                providers=providers,
                provider_options=_provider_options(config, providers),
            )
        except Exception as err:  # onnxruntime raises its own untyped exceptions
            raise InferenceError(
                f"onnxruntime cannot load {onnx_path}: {err}. Check that the file is a complete "
                f"ONNX model (opset supported by onnxruntime {ort.__version__})."
            ) from err
        self.path = Path(onnx_path)
        self.providers: tuple[str, ...] = tuple(self._session.get_providers())
        self.inputs = tuple(_tensor_info(a) for a in self._session.get_inputs())
        self.outputs = tuple(_tensor_info(a) for a in self._session.get_outputs())

    def run(self, feeds: Mapping[str, NDArray[Any]]) -> dict[str, NDArray[Any]]:
        """Run the graph; returns every output by name.

        Raises:
            InferenceError: onnxruntime rejected the inputs.
        """
        try:
            values = self._session.run(None, dict(feeds))
        except Exception as err:  # onnxruntime raises its own untyped exceptions
            raise self._run_failed("onnxruntime", feeds, err) from err
        return {info.name: np.asarray(v) for info, v in zip(self.outputs, values, strict=True)}


def _tensor_info(arg: Any) -> TensorInfo:
    shape = tuple(d if isinstance(d, int) and d >= 0 else None for d in arg.shape)
    return TensorInfo(name=str(arg.name), shape=shape, dtype=str(arg.type))
