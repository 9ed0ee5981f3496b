"""The bundled model sets, by name: ``real`` (trained on real sensor data, for a user's
recordings; the default) and ``sim`` (trained on semfuse's simulator, for simulated
flights). The models themselves are in ``bundled/<set>/<role>/``."""

MODEL_SETS: tuple[str, ...] = ("real", "sim")
DEFAULT_MODEL_SET = "real"
