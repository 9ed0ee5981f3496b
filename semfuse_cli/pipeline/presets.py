"""Named config presets: ``semfuse process --preset NAME``.

A preset is a list of ``--set`` overrides, applied over the config file (or the defaults)
and under the command line's own ``--set``. ``paper`` runs the method as the paper
describes it (Sec. III-C), so that it and semfuse's defaults compare on one flight: no
occlusion test (the paper projects every point that falls into an image) and the
clustering sentence read literally (every depth cluster of a box keeps its own nearest
25 %, see :mod:`semfuse_cli.fusion.foreground`), in the cloud and the image path.
"""

from __future__ import annotations

from semfuse_cli.errors import ConfigError
from semfuse_cli.pipeline.config import ProcessConfig, apply_settings

PRESETS: dict[str, tuple[str, ...]] = {
    "paper": (
        "fusion.cloud.occlusion=none",
        "fusion.cloud.cluster_rule=per_cluster",
        "fusion.image.cluster_rule=per_cluster",
    ),
}


def apply_preset(config: ProcessConfig, name: str | None) -> ProcessConfig:
    """``config`` with the preset ``name``'s settings (None: unchanged).

    Raises:
        ConfigError: an unknown preset (the message lists the known ones).
    """
    if name is None:
        return config
    settings = PRESETS.get(name)
    if settings is None:
        raise ConfigError(
            f"--preset {name!r} is not a preset; choose one of: {', '.join(sorted(PRESETS))}."
        )
    return apply_settings(config, settings)
