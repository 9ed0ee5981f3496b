"""Bad ground truth for ``evaluate``, incomplete runs for ``evaluate`` and ``export``, and
damaged map files (``map/semantic_map.npz``)."""

from __future__ import annotations

import io
import json
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import yaml

from faults import commands, mutate
from faults.assets import Assets, copy_into
from faults.case import EITHER, ERROR, Case, Plan, Step

GtEdit = Callable[[Path], object]


def _ply(path: Path, columns: dict[str, np.ndarray]) -> None:
    from semfuse_cli.io.ply import PlyElement, ply_properties, write_ply

    dtype = np.dtype([(name, values.dtype) for name, values in columns.items()])
    records = np.zeros(len(next(iter(columns.values()))), dtype)
    for name, values in columns.items():
        records[name] = values
    write_ply(path, PlyElement("vertex", len(records), ply_properties(dtype)), [records])


def _columns(path: Path) -> dict[str, np.ndarray]:
    from semfuse_cli.io.ply import read_ply

    return {k: np.asarray(v) for k, v in read_ply(path).items()}


def _rewrite(change: Callable[[dict[str, np.ndarray]], dict[str, np.ndarray]]) -> GtEdit:
    return lambda path: _ply(path, change(_columns(path)))


def _without_label(c: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {k: v for k, v in c.items() if k != "label"}


def _labels(value: int) -> Callable[[dict[str, np.ndarray]], dict[str, np.ndarray]]:
    return lambda c: {**c, "label": np.full_like(c["label"], value)}


def _some_labels(value: int) -> Callable[[dict[str, np.ndarray]], dict[str, np.ndarray]]:
    def change(c: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        label = c["label"].copy()
        label[::3] = value
        return {**c, "label": label}

    return change


def _shift(c: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {**c, "x": c["x"] + np.float32(10000.0)}


def _nan_xyz(c: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {**c, "x": np.full_like(c["x"], np.nan)}


def _float_label(c: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {**c, "label": c["label"].astype(np.float32) + np.float32(0.5)}


def _empty(c: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {k: v[:0] for k, v in c.items()}


def _header_only(count: int) -> GtEdit:
    def edit(path: Path) -> None:
        data = path.read_bytes()
        end = data.index(b"end_header\n") + len(b"end_header\n")
        header = data[:end].decode("ascii")
        lines = [
            f"element vertex {count}" if ln.startswith("element vertex") else ln
            for ln in header.splitlines()
        ]
        path.write_bytes(("\n".join(lines) + "\n").encode("ascii"))

    return edit


def _ascii_garbage(path: Path) -> None:
    path.write_text(
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
        "property float z\nproperty uchar label\nend_header\n1 2 3 4\nfive six seven eight\n9 9\n"
    )


def _sidecar(change: Callable[[dict[str, object]], object]) -> GtEdit:
    def edit(path: Path) -> None:
        side = path.with_suffix(".yaml")
        data = yaml.safe_load(side.read_text())
        side.write_text(yaml.safe_dump(change(data)))

    return edit


def _sidecar_text(text: str) -> GtEdit:
    return lambda path: path.with_suffix(".yaml").write_text(text)


def _gt_edits() -> dict[str, tuple[GtEdit, frozenset[int]]]:
    return {
        "no-label-property": (_rewrite(_without_label), ERROR),
        "labels-outside-taxonomy": (_rewrite(_labels(200)), ERROR),
        "some-labels-outside-taxonomy": (_rewrite(_some_labels(77)), EITHER),
        "all-unlabeled": (_rewrite(_labels(255)), ERROR),
        "empty-map": (_rewrite(_empty), ERROR),
        "far-away": (_rewrite(_shift), ERROR),
        "nan-coordinates": (_rewrite(_nan_xyz), ERROR),
        "float-labels": (_rewrite(_float_label), EITHER),
        "header-only": (_header_only(35666), ERROR),
        "declares-10e12-vertices": (_header_only(10**12), ERROR),
        "truncated-half": (lambda p: mutate.truncate_fraction(p, 0.5), ERROR),
        "random-bytes": (lambda p: p.write_bytes(bytes(range(256)) * 100), ERROR),
        "ascii-garbage": (_ascii_garbage, ERROR),
        "sidecar-not-yaml": (_sidecar_text("voxel_size: [0.25\n"), ERROR),
        "sidecar-list": (_sidecar_text("- 0.25\n"), ERROR),
        "sidecar-voxel-size-zero": (_sidecar(lambda d: {**d, "voxel_size": 0}), ERROR),
        "sidecar-voxel-size-text": (_sidecar(lambda d: {**d, "voxel_size": "quarter"}), ERROR),
        "sidecar-label-set-unknown": (_sidecar(lambda d: {**d, "label_set": "cityscapes9"}), ERROR),
        "sidecar-missing": (lambda p: p.with_suffix(".yaml").unlink(), EITHER),
        "sidecar-binary": (
            lambda p: p.with_suffix(".yaml").write_bytes(b"\xff\xfe\x00garbage"),
            ERROR,
        ),
    }


def _rewritten(run: Path) -> tuple[Path, ...]:
    """What ``evaluate`` rewrites in a run on purpose: the run's page, with its evaluation."""
    return (run / "report.html",)


def _evaluate_with(edit: GtEdit, expect: frozenset[int]) -> Callable[[Assets, Path], Plan]:
    def build(assets: Assets, folder: Path) -> Plan:
        run = copy_into(assets.run(), folder)
        gt = copy_into(assets.ground_truth(), folder / "gt")
        copy_into(assets.ground_truth().with_suffix(".yaml"), folder / "gt")
        edit(gt)
        return Plan([commands.evaluate(run, "-g", gt, expect=expect)], replaceable=_rewritten(run))

    return build


def _evaluate_path(make: Callable[[Path], Path]) -> Callable[[Assets, Path], Plan]:
    def build(assets: Assets, folder: Path) -> Plan:
        run = copy_into(assets.run(), folder)
        return Plan([commands.evaluate(run, "-g", make(folder))], replaceable=_rewritten(run))

    return build


# --------------------------------------------------------------------------- runs
RunEdit = Callable[[Path], object]


def _drop(rel: str) -> RunEdit:
    def edit(run: Path) -> None:
        target = run / rel
        if target.is_dir():
            import shutil

            shutil.rmtree(target)
        else:
            target.unlink()

    return edit


def _first_cloud(fn: Callable[[Path], object]) -> RunEdit:
    return lambda run: fn(sorted((run / "clouds").glob("scan_*.ply"))[0])


def _report(change: Callable[[dict[str, object]], dict[str, object]]) -> RunEdit:
    def edit(run: Path) -> None:
        path = run / "run.json"
        path.write_text(json.dumps(change(json.loads(path.read_text()))))

    return edit


NPZ = "map/semantic_map.npz"


def _npz(fn: Callable[[Path], object]) -> RunEdit:
    return lambda run: fn(run / NPZ)


def _npz_members(change: Callable[[dict[str, np.ndarray]], dict[str, np.ndarray]]) -> RunEdit:
    def edit(run: Path) -> None:
        path = run / NPZ
        with np.load(path) as npz:
            arrays = {k: npz[k] for k in npz.files}
        buffer = io.BytesIO()
        np.savez(buffer, **change(arrays))  # type: ignore[arg-type]
        path.write_bytes(buffer.getvalue())

    return edit


def _object_member(arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    out = dict(arrays)
    out["voxel_keys"] = np.array([{"a": 1}, None], dtype=object)
    return out


def _mismatched(arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {**arrays, "voxel_mean": arrays["voxel_mean"][:10]}


def _npz_stored_member(run: Path) -> None:
    """Replace one member of the npz by bytes that are no .npy file (the zip stays valid)."""
    path = run / NPZ
    members = {}
    with zipfile.ZipFile(path) as z:
        for name in z.namelist():
            members[name] = z.read(name)
    members["voxel_keys.npy"] = b"\x93NUMPY garbage"
    with zipfile.ZipFile(path, "w") as z:
        for name, data in members.items():
            z.writestr(name, data)


def _run_edits() -> dict[str, tuple[RunEdit, tuple[str, ...], frozenset[int]]]:
    """name -> (edit, commands it is tried with: evaluate / export-ply / export-npz, exits)."""
    both = ("evaluate", "export-ply")
    return {
        "marker-without-run-json": (_drop("run.json"), (*both, "export-npz"), ERROR),
        "run-json-not-json": (lambda r: (r / "run.json").write_text("{not json"), both, ERROR),
        "run-json-interrupted": (_report(lambda d: {**d, "interrupted": True}), both, EITHER),
        "run-json-error": (_report(lambda d: {**d, "error": "disk full"}), both, EITHER),
        "clouds-deleted": (_drop("clouds"), ("evaluate",), ERROR),
        "cloud-truncated": (
            _first_cloud(lambda p: mutate.truncate_fraction(p, 0.5)),
            ("evaluate",),
            ERROR,
        ),
        "cloud-zeroed-header": (
            _first_cloud(lambda p: mutate.zero(p, 0, 64)),
            ("evaluate",),
            ERROR,
        ),
        "map-folder-deleted": (_drop("map"), ("export-ply",), ERROR),
        "npz-truncated": (
            _npz(lambda p: mutate.truncate_fraction(p, 0.5)),
            ("export-ply", "export-npz"),
            ERROR,
        ),
        "npz-zeroed-middle": (
            _npz(lambda p: mutate.zero(p, p.stat().st_size // 2, 65536)),
            ("export-ply", "export-npz"),
            ERROR,
        ),
        "npz-random-bytes": (
            _npz(lambda p: p.write_bytes(bytes(range(256)) * 40)),
            ("export-ply", "export-npz"),
            ERROR,
        ),
        "npz-empty": (_npz(lambda p: p.write_bytes(b"")), ("export-ply", "export-npz"), ERROR),
        "npz-missing-member": (
            _npz_members(lambda a: {k: v for k, v in a.items() if k != "voxel_keys"}),
            ("export-ply", "export-npz"),
            ERROR,
        ),
        "npz-object-member": (_npz_members(_object_member), ("export-ply", "export-npz"), ERROR),
        "npz-mismatched-lengths": (_npz_members(_mismatched), ("export-ply", "export-npz"), ERROR),
        "npz-member-not-npy": (_npz_stored_member, ("export-ply", "export-npz"), ERROR),
    }


def _on_run(edit: RunEdit, command: str, expect: frozenset[int]) -> Callable[[Assets, Path], Plan]:
    def build(assets: Assets, folder: Path) -> Plan:
        run = copy_into(assets.run(), folder)
        edit(run)
        step: Step
        if command == "evaluate":
            step = commands.evaluate(run, "-g", assets.ground_truth(), expect=expect)
        elif command == "export-ply":
            step = commands.export_map(run, folder / "exported.ply", expect=expect)
        else:
            step = commands.export_map(
                run, folder / "exported.npz", "--format", "npz", expect=expect
            )
        return Plan([step], replaceable=_rewritten(run) if command == "evaluate" else ())

    return build


def cases() -> list[Case]:
    out = []
    for name, (edit, expect) in _gt_edits().items():
        out.append(
            Case(f"gt-{name}", "ground_truth", f"evaluate -g: {name}", _evaluate_with(edit, expect))
        )
    out.append(
        Case(
            "gt-missing",
            "ground_truth",
            "evaluate -g names no file",
            _evaluate_path(lambda f: f / "none.ply"),
        )
    )
    out.append(
        Case(
            "gt-folder",
            "ground_truth",
            "evaluate -g names a folder",
            _evaluate_path(lambda f: f / "user_files"),
        )
    )
    for name, (edit, commands_, expect) in _run_edits().items():
        for command in commands_:
            what = f"{command} on a run with {name.replace('-', ' ')}"
            out.append(
                Case(f"{name}-{command}", "ground_truth", what, _on_run(edit, command, expect))
            )
    return out
