"""LiteRT (TensorFlow Lite) sessions: ``.tflite`` models behind the same interface as
:class:`~semfuse_cli.models.runtime.OnnxSession`.

Two things differ from onnxruntime and are handled here:

* **Intermediate outputs.** Segmentation models exported for edge accelerators end in an
  ``ArgMax`` (the DeepLab EdgeTPU models do); the fusion needs the class scores before it.
  A manifest's ``outputs`` names such tensors. The flatbuffer is then rewritten in memory:
  the named tensors become the graph outputs and every operator they do not depend on is
  dropped, so the full-resolution up-sampling and the arg-max are not computed at all.
* **Quantization.** uint8/int8 outputs are dequantized with their scale and zero point, so
  decoders see real-valued logits; quantized inputs are fed as the manifest's raw pixels.
"""

from __future__ import annotations

import contextlib
import os
import queue
import sys
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from semfuse_cli.models.errors import InferenceError, ModelError
from semfuse_cli.models.runtime import GraphSession, RuntimeConfig, TensorInfo

#: numpy dtypes as onnxruntime's type strings, which :class:`TensorInfo` carries.
_TYPE_NAMES: Mapping[str, str] = {
    "float32": "tensor(float)",
    "float16": "tensor(float16)",
    "float64": "tensor(double)",
    "uint8": "tensor(uint8)",
    "int8": "tensor(int8)",
    "int16": "tensor(int16)",
    "int32": "tensor(int32)",
    "int64": "tensor(int64)",
    "bool": "tensor(bool)",
}

INSTALL_HINT = "pip install ai-edge-litert"


class LiteRtMissingError(ModelError):
    """A ``.tflite`` model was asked for, but LiteRT is not installed."""


def _interpreter_class() -> Any:
    try:
        from ai_edge_litert.interpreter import Interpreter
    except ImportError as err:
        raise LiteRtMissingError(
            f"LiteRT is not installed, so .tflite models cannot run: {INSTALL_HINT} "
            "(or use an .onnx export of the model)."
        ) from err
    return Interpreter


class LiteRtSession(GraphSession):
    """One loaded ``.tflite`` graph: its inputs, outputs and a ``run`` on named arrays.

    ``outputs`` names the tensors to read (by their name in the flatbuffer); empty keeps the
    graph's own outputs. ``copies``: interpreters kept, so that many ``run`` calls proceed
    at once (LiteRT releases the GIL while one runs). ``providers`` is
    ``("LiteRT-XNNPACK",)``: LiteRT's CPU delegate.
    """

    def __init__(
        self,
        path: Path,
        config: RuntimeConfig | None = None,
        outputs: Sequence[str] = (),
        copies: int = 1,
    ) -> None:
        interpreter_class = _interpreter_class()
        config = config or RuntimeConfig()
        self.path = Path(path)
        try:
            content = self.path.read_bytes()
        except OSError as err:
            raise InferenceError(f"cannot read {self.path}: {err.strerror or err}.") from err
        if outputs:
            content = with_outputs(content, outputs, self.path)
        threads = config.intra_op_num_threads or None
        # An interpreter holds one set of tensors: ``copies`` of them let that many calls
        # (the tiles of one frame, a rig's cameras) run at once; more calls wait for one.
        self._free: queue.SimpleQueue[Any] = queue.SimpleQueue()
        try:
            with _native_stderr_captured() as said:
                for _ in range(max(1, copies)):
                    interpreter = interpreter_class(model_content=content, num_threads=threads)
                    interpreter.allocate_tensors()
                    self._free.put(interpreter)
        except Exception as err:  # LiteRT raises ValueError/RuntimeError with its own text
            detail = " ".join(said).replace("\n", " ")
            raise InferenceError(
                f"LiteRT cannot load {self.path}: {err} {detail}. Check that the file is a "
                "complete .tflite model."
            ) from err
        self.providers: tuple[str, ...] = ("LiteRT-XNNPACK",)
        self._inputs = interpreter.get_input_details()
        self._outputs = interpreter.get_output_details()
        self.inputs = tuple(_tensor_info(d, dequantized=False) for d in self._inputs)
        self.outputs = tuple(_tensor_info(d, dequantized=True) for d in self._outputs)

    def run(self, feeds: Mapping[str, NDArray[Any]]) -> dict[str, NDArray[Any]]:
        """Run the graph; every output by name, quantized outputs dequantized to float32.

        Raises:
            InferenceError: LiteRT rejected the inputs.
        """
        by_name = {d["name"]: d for d in self._inputs}
        interpreter = self._free.get()
        try:
            try:
                for name, value in feeds.items():
                    interpreter.set_tensor(by_name[name]["index"], value)
                interpreter.invoke()
            except Exception as err:  # LiteRT raises ValueError with its own text
                raise self._run_failed("LiteRT", feeds, err) from err
            return {
                d["name"]: _dequantized(interpreter.get_tensor(d["index"]), d)
                for d in self._outputs
            }
        finally:
            self._free.put(interpreter)


@contextlib.contextmanager
def _native_stderr_captured() -> Iterator[list[str]]:
    """Hold back what LiteRT's C++ code prints on file descriptor 2 while a model loads
    (its "Created TensorFlow Lite XNNPACK delegate" info line on every load); the text is
    put in the yielded list for an error message. Models load before the pipeline starts
    its threads, so nothing else is writing then."""
    said: list[str] = []
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield said
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            said.append(sink.read().decode(errors="replace").strip())


def _dequantized(value: NDArray[Any], detail: Mapping[str, Any]) -> NDArray[Any]:
    scale, zero_point = detail.get("quantization", (0.0, 0))
    if not scale or value.dtype.kind not in "iu":
        return value
    out = value.astype(np.float32)
    out -= np.float32(zero_point)
    out *= np.float32(scale)
    return out


def _tensor_info(detail: Mapping[str, Any], *, dequantized: bool) -> TensorInfo:
    shape = tuple(
        int(d) if d >= 0 else None for d in detail.get("shape_signature", detail["shape"])
    )
    scale = detail.get("quantization", (0.0, 0))[0]
    dtype = np.dtype(detail["dtype"]).name
    if dequantized and scale and dtype in ("uint8", "int8"):
        dtype = "float32"  # dequantized by run()
    return TensorInfo(name=str(detail["name"]), shape=shape, dtype=_TYPE_NAMES.get(dtype, dtype))


def tensor_names(content: bytes) -> list[str]:
    """The names of every tensor of the first subgraph of a ``.tflite`` flatbuffer."""
    from ai_edge_litert import schema_py_generated as schema

    model = schema.Model.GetRootAs(content, 0)
    graph = model.Subgraphs(0)
    return [graph.Tensors(i).Name().decode() for i in range(graph.TensorsLength())]


def with_outputs(content: bytes, names: Sequence[str], path: Path) -> bytes:
    """The flatbuffer with ``names`` as its outputs and the operators they do not need
    dropped.

    Raises:
        InferenceError: a name is not a tensor of the graph (the message lists the closest).
    """
    import flatbuffers
    from ai_edge_litert import schema_py_generated as schema

    model = schema.ModelT.InitFromPackedBuf(bytearray(content), 0)
    graph = model.subgraphs[0]
    index = {t.name.decode(): i for i, t in enumerate(graph.tensors)}
    wanted = []
    for name in names:
        if name not in index:
            raise InferenceError(_unknown_tensor(name, list(index), path))
        wanted.append(index[name])
    producer = {int(o): k for k, op in enumerate(graph.operators) for o in op.outputs}
    needed: set[int] = set()
    stack, seen = list(wanted), set()
    while stack:
        tensor = stack.pop()
        if tensor in seen or tensor < 0:
            continue
        seen.add(tensor)
        op = producer.get(tensor)
        if op is not None and op not in needed:
            needed.add(op)
            stack.extend(int(i) for i in graph.operators[op].inputs)
    graph.operators = [op for k, op in enumerate(graph.operators) if k in needed]
    graph.outputs = np.asarray(wanted, dtype=np.int32)
    builder = flatbuffers.Builder(len(content) + 4096)
    builder.Finish(model.Pack(builder), file_identifier=b"TFL3")
    return bytes(builder.Output())


def _unknown_tensor(name: str, known: list[str], path: Path) -> str:
    import difflib

    close = difflib.get_close_matches(name, known, n=3, cutoff=0.3)
    hint = f" Closest: {'; '.join(close)}." if close else ""
    return (
        f"{path} has no tensor '{name}' (manifest key 'outputs'); it has {len(known)} "
        f"tensors.{hint} Name a tensor of the graph, or drop 'outputs' to read the graph's "
        "own outputs."
    )
