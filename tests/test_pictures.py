"""Animations and the ParaView export of a run, read back.

The run: a 4 m square net (49 nodes, 84 elements) fired two-step in vacuum,
0.4 s in 21 records (under a second). Its bullets pull elements taut from
about 0.28 s on, so tension is zero in some records and up to ~85 N in
others: a comparison of tensions cannot pass on zeros alone.

An animation is decoded (pillow for GIF, imageio-ffmpeg's ffmpeg for MP4)
and its frames counted; what a frame holds is checked on the figure itself
(segments, colours, limits, time stamp). The export is read back with meshio
(VTU, and XDMF through meshio.xdmf.TimeSeriesReader) and compared with the
trajectory file value for value.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import matplotlib
import numpy as np
import pytest
import xarray as xr

import pynet
from pynet import animation
from pynet.cli import main as cli_main

matplotlib.use("Agg")

CASES = Path(__file__).resolve().parent.parent / "cases"
RECORDS = 21


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """(path of the trajectory file, its Dataset)."""
    net = pynet.rhombic_net(4, diameter=4.0, grid=0.5, mass=0.02)
    case = pynet.Case(net, pynet.two_step(10.0, 15.0, 25.0, 0.5, bullet_mass=1.0), scene="vacuum",
                      solver=pynet.Solver(rtol=1e-5, atol=1e-5), output=pynet.Output(t_end=0.4, interval=0.02))
    path = tmp_path_factory.mktemp("run") / "net.nc"
    dataset = case.run(path)
    assert dataset.sizes["time"] == RECORDS
    # the premise of every tension check below
    assert float(dataset.tension.max()) > 10.0 and float(dataset.tension.isel(time=0).max()) == 0.0
    return path, dataset


def gif_frames(path):
    from PIL import Image

    with Image.open(path) as image:
        frames = []
        for k in range(image.n_frames):
            image.seek(k)
            frames.append((np.asarray(image.convert("RGB")), image.info.get("duration")))
        return frames


def paraview_reader(path):
    import meshio

    return meshio.xdmf.TimeSeriesReader(path)


# ------------------------------------------------------------- animation files
def test_gif_has_one_frame_per_kept_record_and_the_net_moves(run, tmp_path):
    path, dataset = run
    out = pynet.animate(path, tmp_path / "net.gif", every=3, fps=5, progress=False)
    assert out == tmp_path / "net.gif"
    frames = gif_frames(out)
    assert len(frames) == math.ceil(RECORDS / 3) == 7
    assert frames[0][0].shape == (600, 800, 3)  # 8 x 6 in at 100 dpi
    assert all(duration == 200 for _, duration in frames)  # 5 frames per second
    # the picture changes from frame to frame (the net deploys, the time stamp runs)
    assert all(np.any(a[0] != b[0]) for a, b in zip(frames, frames[1:]))


def test_mp4_decodes_to_one_frame_per_kept_record(run, tmp_path):
    import imageio_ffmpeg  # a declared dependency: its absence fails here, it does not skip
    path, _ = run
    out = pynet.animate(path, tmp_path / "net.mp4", every=2, fps=10, tension=True, progress=False)
    assert out.read_bytes()[4:8] == b"ftyp"  # an ISO media (MP4) file
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert frames == math.ceil(RECORDS / 2) == 11
    assert seconds == pytest.approx(1.1, abs=0.05)
    reader = imageio_ffmpeg.read_frames(str(out))
    meta = next(reader)
    assert tuple(meta["size"]) == (800, 600)
    decoded = [np.frombuffer(frame, np.uint8) for frame in reader]
    assert len(decoded) == 11 and np.any(decoded[0] != decoded[-1])


def test_default_name_and_format_follow_the_input_and_ffmpeg(run, tmp_path, monkeypatch):
    path, dataset = run
    # imageio-ffmpeg is declared, so an ffmpeg is always found and the default is MP4
    assert animation.find_ffmpeg() is not None
    local = tmp_path / "copy.nc"
    local.write_bytes(Path(path).read_bytes())
    assert pynet.animate(local, every=10, progress=False) == tmp_path / "copy.mp4"
    monkeypatch.setattr(animation, "find_ffmpeg", lambda: None)
    out = pynet.open_dataset(local).pynet.animate(every=10, progress=False)
    assert out == tmp_path / "copy.gif" and len(gif_frames(out)) == 3
    with pytest.raises(pynet.OutputError, match="MP4 needs ffmpeg.*format='gif'"):
        pynet.animate(local, tmp_path / "x.mp4", progress=False)
    # a path without a known suffix takes the format's
    assert pynet.animate(local, tmp_path / "plain", format="gif", every=10, progress=False) \
        == tmp_path / "plain.gif"


# ------------------------------------------------------------- what a frame holds
def picture(dataset, **options):
    settings = dict(view="xz", elevation=25.0, azimuth=-60.0, tension=False, tension_max=None, dpi=100,
                    size=None, title=None)
    settings.update(options)
    frames = np.arange(dataset.sizes["time"])
    return animation._Picture(dataset, frames, **settings)


def test_frame_draws_the_elements_markers_and_time_of_its_record(run):
    _, dataset = run
    import matplotlib.pyplot as plt

    shown = picture(dataset, view="xz")
    try:
        record = 17
        shown.draw(record)
        position = dataset.position.isel(time=record).sel(spatial=["x", "z"]).values
        elements = dataset.element_node.values
        np.testing.assert_array_equal(np.asarray(shown.segments.get_segments()), position[elements])
        bullets = pynet.indexes.bullet_nodes(dataset)
        (nodes, line), (cap, cap_line) = shown.markers
        np.testing.assert_array_equal(nodes, bullets)
        np.testing.assert_array_equal(np.column_stack(line.get_data()), position[bullets])
        assert cap_line.get_label() == "cap" and list(cap) == [int(dataset.attrs["centre_node"])]
        assert shown.stamp.get_text() == "t = 0.34 s"
        assert shown.axes.get_xlabel() == "x [m]" and shown.axes.get_ylabel() == "z [m]"
        # fixed limits hold every node of every record, not only this one's
        everything = dataset.position.sel(spatial=["x", "z"]).values.reshape(-1, 2)
        (x0, x1), (z0, z1) = shown.axes.get_xlim(), shown.axes.get_ylim()
        assert x0 < everything[:, 0].min() and everything[:, 0].max() < x1
        assert z0 < everything[:, 1].min() and everything[:, 1].max() < z1
        assert shown.colorbar is None
    finally:
        plt.close(shown.figure)


def test_tension_colours_taut_elements_on_a_run_wide_scale(run):
    _, dataset = run
    import matplotlib.pyplot as plt

    shown = picture(dataset, view="3d", tension=True)
    try:
        assert shown.colorbar.ax.get_ylabel() == "tension [N] (grey: slack)"
        assert shown.segments.norm.vmin == 0.0
        assert shown.segments.norm.vmax == pytest.approx(float(dataset.tension.max()))
        for record in (0, 17):
            shown.draw(record)
            tension = dataset.tension.isel(time=record).values
            array = shown.segments.get_array()
            np.testing.assert_array_equal(array.mask, tension <= 0)  # slack: the grey 'bad' colour
            np.testing.assert_array_equal(array.compressed(), tension[tension > 0])
        assert np.count_nonzero(tension > 0) > 10  # record 17 has many taut elements
        assert shown.axes.get_zlabel() == "z [m]"
    finally:
        plt.close(shown.figure)
    capped = picture(dataset, view="xy", tension=True, tension_max=5.0)
    try:
        assert capped.segments.norm.vmax == 5.0 and capped.colorbar.extend == "max"
    finally:
        plt.close(capped.figure)


def test_time_stamp_has_the_decimals_of_the_record_interval():
    assert animation._time_format(np.array([0.0, 0.03, 0.06])).format(0.06) == "t = 0.06 s"
    assert animation._time_format(np.array([0.0, 0.0025, 0.005])).format(0.0025) == "t = 0.0025 s"
    assert animation._time_format(np.array([0.0, 1.0, 2.0])).format(2.0) == "t = 2 s"
    assert animation._time_format(np.array([0.5])).format(0.5) == "t = 0.5 s"


@pytest.mark.slow
def test_every_view_renders(run, tmp_path):
    path, _ = run
    for view in animation.VIEWS:
        frames = gif_frames(pynet.animate(path, tmp_path / f"{view}.gif", every=10, view=view, progress=False))
        assert len(frames) == 3, view


def test_net_without_elements_is_drawn_and_exported_as_points(tmp_path):
    mesh = pynet.Mesh(position=[[0, 0, 0], [1, 0, 0], [0, 1, 0]], element_nodes=np.zeros((0, 2), int),
                      rest_length=[], diameter=[], point_mass=[1, 1, 1],
                      velocity=[[0, 0, 1], [0, 1, 0], [1, 0, 0]])
    dataset = pynet.Case(mesh, scene="vacuum", output=pynet.Output(t_end=0.1, interval=0.02)).run(tmp_path / "p.nc")
    assert "element" not in dataset.sizes
    assert len(gif_frames(pynet.animate(dataset, tmp_path / "p.gif", progress=False))) == 6
    import meshio

    out = pynet.export_paraview(dataset, tmp_path / "p.pvd", progress=False)
    mesh = meshio.read(out.with_suffix("") / "p_000005.vtu")
    assert mesh.cells[0].type == "vertex" and len(mesh.cells[0].data) == 3
    np.testing.assert_array_equal(mesh.points, dataset.position.isel(time=5).values)
    with pytest.raises(pynet.InputError, match="tension=True needs the file's tension"):
        pynet.animate(dataset, tmp_path / "q.gif", tension=True)


# ------------------------------------------------------------- ParaView export
def test_vtu_collection_reads_back_equal_to_the_trajectory(run, tmp_path):
    import meshio

    path, dataset = run
    out = pynet.export_paraview(path, tmp_path / "net.pvd", progress=False)
    assert out == tmp_path / "net.pvd"
    entries = ET.parse(out).getroot().find("Collection").findall("DataSet")
    assert len(entries) == RECORDS
    times = [float(entry.get("timestep")) for entry in entries]
    np.testing.assert_array_equal(times, dataset.time.values)
    elements = dataset.element_node.transpose("element", "end").values
    for record, entry in enumerate(entries):
        mesh = meshio.read(out.parent / entry.get("file"))
        at = dataset.isel(time=record)
        np.testing.assert_array_equal(mesh.points, at.position.values)
        assert [block.type for block in mesh.cells] == ["line"]
        np.testing.assert_array_equal(mesh.cells[0].data, elements)
        np.testing.assert_array_equal(mesh.cell_data["tension"][0], at.tension.values)
        np.testing.assert_array_equal(mesh.point_data["velocity"], at.velocity.values)
        np.testing.assert_array_equal(mesh.point_data["node_mass"], dataset.node_mass.values)
        np.testing.assert_array_equal(mesh.point_data["point_mass"], dataset.node_point_mass.values)
    # a second, sparser export into the same place leaves only its own records
    pynet.export_paraview(path, out, every=5, progress=False)
    entries = ET.parse(out).getroot().find("Collection").findall("DataSet")
    assert [float(entry.get("timestep")) for entry in entries] == list(dataset.time.values[::5])
    assert sorted(p.name for p in (tmp_path / "net").iterdir()) == sorted(Path(e.get("file")).name for e in entries)


def test_xdmf_time_series_reads_back_equal_to_the_trajectory(run, tmp_path):
    import meshio

    _, dataset = run
    out = dataset.pynet.to_paraview(tmp_path / "xdmf" / "net.xdmf", every=2, progress=False)
    assert out == tmp_path / "xdmf" / "net.xdmf" and out.with_suffix(".h5").is_file()
    kept = np.arange(0, RECORDS, 2)
    with meshio.xdmf.TimeSeriesReader(out) as reader:
        assert reader.num_steps == len(kept) == 11
        points, cells = reader.read_points_cells()
        assert [block.type for block in cells] == ["line"]
        np.testing.assert_array_equal(cells[0].data, dataset.element_node.values)
        for step, record in enumerate(kept):
            time, point_data, cell_data = reader.read_data(step)
            at = dataset.isel(time=record)
            assert time == float(at.time)
            np.testing.assert_array_equal(cell_data["tension"][0], at.tension.values)
            np.testing.assert_array_equal(point_data["velocity"], at.velocity.values)
            np.testing.assert_array_equal(point_data["node_mass"], dataset.node_mass.values)
            # each step has its own geometry: read that grid's with the same reader
            reader.mesh_grid = reader.collection[step]
            points, _ = reader.read_points_cells()
            np.testing.assert_array_equal(points, at.position.values)
    assert float(dataset.tension.isel(time=kept).max()) > 10.0  # the comparison saw taut elements


# ------------------------------------------------------------- bad input
@pytest.mark.parametrize("options, message", [
    (dict(view="top"), r"view must be one of '3d', 'xy', 'xz', 'yz', 'plan', got 'top'"),
    (dict(format="avi"), r"format must be one of 'mp4', 'gif', got 'avi'"),
    (dict(every=0), r"every must be an integer >= 1, got 0"),
    (dict(every=1.5), r"every must be an integer >= 1, got 1.5"),
    (dict(fps=-1), r"fps must be a real number > 0, got -1"),
    (dict(elevation=float("nan")), r"elevation must be a finite real number"),
    (dict(tension_max=0), r"tension_max must be a real number > 0"),
    (dict(path="net.avi"), r"must end in .mp4 or .gif"),
    (dict(path="net.gif", format="mp4"), r"format 'mp4' writes a .mp4 file, not 'net.gif'"),
])
def test_bad_animation_options_name_the_parameter(run, options, message):
    path, _ = run
    with pytest.raises(pynet.InputError, match=message):
        pynet.animate(path, **({"path": "unused.gif"} | options), progress=False)


@pytest.mark.parametrize("options, message", [
    (dict(format="vtk"), r"format must be one of 'vtu', 'xdmf', got 'vtk'"),
    (dict(every=-2), r"every must be an integer >= 1, got -2"),
    (dict(path="net.pvd", format="xdmf"), r"format 'xdmf' writes a .xdmf file, not 'net.pvd'"),
])
def test_bad_export_options_name_the_parameter(run, options, message):
    path, _ = run
    with pytest.raises(pynet.InputError, match=message):
        pynet.export_paraview(path, **({"path": "unused.pvd"} | options), progress=False)


def test_what_is_not_a_trajectory_is_refused_clearly(tmp_path):
    for function, name in ((pynet.animate, "animate"), (pynet.export_paraview, "export")):
        with pytest.raises(pynet.InputError, match=f"{name}: '.*quick.nml' is not a pynet trajectory"):
            function(CASES / "quick.nml")
        with pytest.raises(pynet.InputError, match=f"{name}: '.*quick_mesh.nc' is not a pynet trajectory"):
            function(CASES / "quick_mesh.nc")
        with pytest.raises(pynet.InputError, match=f"{name}: the dataset is not a pynet trajectory: it has no "
                                                   r"position\(time, node, spatial\)"):
            function(xr.Dataset({"status": ("run", np.array(["completed"]))}))
        with pytest.raises(pynet.OutputError, match=f"{name}: no file"):
            function(tmp_path / "missing.nc")
        with pytest.raises(pynet.InputError, match=f"{name}: dataset must be an xarray.Dataset"):
            function([1, 2, 3])


def test_an_in_memory_run_needs_an_output_path():
    net = pynet.rhombic_net(4, diameter=2.0, grid=0.5, mass=0.02)
    dataset = pynet.Case(net, pynet.two_step(10.0, 15.0, 25.0, 0.5, bullet_mass=1.0), scene="vacuum",
                         output=pynet.Output(t_end=0.02, interval=0.01)).run()
    with pytest.raises(pynet.InputError, match="no file on disk.*give path="):
        dataset.pynet.animate()
    with pytest.raises(pynet.InputError, match="no file on disk.*give path="):
        dataset.pynet.to_paraview()


# ------------------------------------------------------------- command line
def test_command_line_animate_and_export(run, tmp_path, capsys):
    path, dataset = run
    local = tmp_path / "cli.nc"
    local.write_bytes(Path(path).read_bytes())
    assert cli_main(["animate", str(local), "--every", "4", "--view", "plan", "--tension", "--format", "gif",
                     "-q"]) == 0
    assert capsys.readouterr().out.strip() == f"wrote {tmp_path / 'cli.gif'}"
    assert len(gif_frames(tmp_path / "cli.gif")) == math.ceil(RECORDS / 4)
    assert cli_main(["export", str(local), "-q"]) == 0
    assert capsys.readouterr().out.strip() == f"wrote {tmp_path / 'cli.pvd'} (open it in ParaView)"
    assert len(list((tmp_path / "cli").glob("cli_*.vtu"))) == RECORDS
    assert cli_main(["export", str(local), "--format", "xdmf", "--every", "10", "-o", str(tmp_path / "x"),
                     "-q"]) == 0
    assert capsys.readouterr().out.strip() == f"wrote {tmp_path / 'x.xdmf'} (open it in ParaView)"
    with paraview_reader(tmp_path / "x.xdmf") as reader:
        assert reader.num_steps == 3
    # bad input: one line naming the problem, a non-zero exit, no traceback
    assert cli_main(["animate", str(CASES / "quick.nml")]) == 1
    assert "error: animate: " in capsys.readouterr().err
    assert cli_main(["animate", str(local), "--every", "0"]) == 1
    assert capsys.readouterr().err.strip() == "error: animate: every must be an integer >= 1, got 0"
    with pytest.raises(SystemExit) as stop:
        cli_main(["export", str(local), "--format", "vtk"])
    assert stop.value.code == 2 and "invalid choice: 'vtk'" in capsys.readouterr().err


@pytest.mark.slow
def test_installed_entry_point_lists_the_picture_commands():
    import subprocess
    import sys

    script = Path(sys.executable).with_name("pynet")
    for command in ("animate", "export"):
        done = subprocess.run([str(script), command, "--help"], capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        assert "--every" in done.stdout and "--format" in done.stdout
