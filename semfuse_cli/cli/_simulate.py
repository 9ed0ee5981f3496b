"""``semfuse simulate``."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Annotated, Any

import typer

from semfuse_cli.cli._output import Output, Quiet, Verbose


def simulate_command(
    out: Annotated[
        Path,
        typer.Argument(
            help="Output log: NAME.mcap, NAME.bag, or a folder name with --format ros2."
        ),
    ],
    duration: Annotated[float, typer.Option(help="Flight length in seconds.")] = 10.0,
    seed: Annotated[int, typer.Option(help="Decides the scene, the agents and all noise.")] = 0,
    fmt: Annotated[
        str, typer.Option("--format", help="Log format: mcap, bag or ros2 (default from OUT).")
    ] = "",
    lidar: Annotated[
        str,
        typer.Option(
            help="os0-128 (the paper's UAV) or hdl-64 (a KITTI-like car; the default of "
            "--rig surround).",
            show_default=False,
        ),
    ] = "",
    columns: Annotated[int, typer.Option(help="LiDAR columns: 512, 1024 or 2048.")] = 1024,
    rig: Annotated[
        str,
        typer.Option(
            help="Cameras: default (one RGB-D, 45 deg down), paper (two stacked RGB-D: "
            "cam_upper, cam_lower, plus thermal) or surround (six RGB cameras around a car). "
            "Default: the config's rig key, else default.",
            show_default=False,
        ),
    ] = "",
    thermal: Annotated[
        bool | None,
        typer.Option(
            "--thermal/--no-thermal",
            help="Simulate the thermal camera (default: on, except for --rig surround).",
            show_default=False,
        ),
    ] = None,
    camera: Annotated[bool, typer.Option(help="Simulate the RGB(-D) cameras.")] = True,
    ground_truth_topics: Annotated[
        bool, typer.Option(help="Also write per-point/per-pixel labels and boxes as topics.")
    ] = True,
    config: Annotated[
        Path | None, typer.Option(help="YAML file with any simulator setting (see docs).")
    ] = None,
    overwrite: Annotated[
        bool,
        typer.Option(
            "--overwrite",
            help="Replace an existing log (and its annotated map) that semfuse wrote; "
            "nothing else is ever replaced.",
        ),
    ] = False,
    verbose: Verbose = 0,
    quiet: Quiet = False,
) -> None:
    """Simulate a UAV (or car) flight over a procedural city, with ground truth.

    Writes the log with LiDAR, RGB-D, thermal, odometry and /tf_static, and beside it the
    annotated voxel map (OUT's stem + .ply, with a .yaml sidecar) for `semfuse evaluate`.
    An existing OUT is replaced only with --overwrite and only when semfuse wrote it.

    Examples:

      semfuse simulate flight.mcap --duration 3

      semfuse simulate car.bag --lidar hdl-64 --duration 20 --seed 3

      semfuse simulate paper_rig.mcap --rig paper --duration 10

      semfuse simulate street.mcap --rig surround --duration 5

      semfuse simulate flight_ros2 --format ros2 --no-thermal

      semfuse simulate flight.mcap --seed 4 --overwrite
    """
    from tqdm import tqdm

    from semfuse_cli.sim import SimConfig, preset_config, simulate
    from semfuse_cli.sim.errors import SimConfigError

    out_ = Output.of(verbose, quiet)
    chosen = fmt or {".mcap": "mcap", ".bag": "bag"}.get(out.suffix.lower(), "ros2")
    data = _read_config(config) if config is not None else None
    sim = preset_config(
        duration_s=duration,
        seed=seed,
        fmt=chosen,
        lidar=lidar or None,
        columns=columns,
        thermal=thermal,
        camera=camera,
        ground_truth_topics=ground_truth_topics,
        rig=rig or "default",
    )
    if data is not None:
        if rig and data.setdefault("rig", rig) != rig:
            raise SimConfigError(
                f"--rig {rig} and the config's rig: {data['rig']} disagree; drop one of them."
            )
        overrides = SimConfig.from_dict(data)
        sim = replace(overrides, duration_s=duration, seed=seed, format=sim.format)
    hide = True if out_.quiet else None  # None: shown on a terminal only
    with tqdm(total=0, unit="msg", desc="simulating", leave=False, disable=hide) as bar:

        def progress(done: int, total: int) -> None:
            bar.total = total
            bar.update(done - bar.n)

        result = simulate(out, sim, progress=progress, overwrite=overwrite)
    out_.result(f"wrote {result.log_path} ({result.wall_s:.1f} s)")
    for topic, count in sorted(result.messages.items()):
        out_.info(f"  {topic}: {count}")
    if result.map_path is not None:
        out_.result(f"annotated map: {result.map_path} ({result.num_voxels} voxels)")


def _read_config(path: Path) -> dict[str, Any]:
    """The simulator config file as a mapping (strict YAML: duplicate keys are errors)."""
    from semfuse_cli.io.mapping_files import FileWording, read_yaml_mapping
    from semfuse_cli.sim.errors import SimConfigError

    wording = FileWording(
        unreadable="{path}: cannot read the simulator config: {err}",
        malformed="{path}: the simulator config is not valid YAML {err}.",
        not_mapping="{path}: the simulator config must be a mapping of settings, got {kind}.",
    )
    return read_yaml_mapping(path, SimConfigError, wording, empty_ok=True)
