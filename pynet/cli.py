"""Command line: ``python -m pynet demo | run | figures | info | sweep | ensemble`` (also installed as ``pynet``)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np


def default_case():
    """The README's default case: a two-step airdrop of a 14 m hexagonal net
    (grid 0.7 m, 331 nodes, 63 g). The cap (1 kg) leaves straight down at
    10 m/s and pulls the net out of the canister; after 2 m the six 1 kg
    bullets fire at 15 m/s, 25 degrees off the axis. Ground scene with air, 1.5 s."""
    from .case import Case, Output, Scene, Solver
    from .launch import two_step
    from .nets import rhombic_net

    net = rhombic_net(corners=6, diameter=14.0, grid=0.7, mass=2.0 * (14.0 / 56.0) ** 2)
    launch = two_step(v1=10.0, v2=15.0, alpha=25.0, ignition_length=2.0, bullet_mass=1.0, cap_mass=1.0)
    return Case(net, launch, scene=Scene(kind="ground"), solver=Solver(rtol=1e-5, atol=1e-5),
                output=Output(t_end=1.5, interval=0.03))


def summarise(dataset, wall_time=None) -> str:
    """A few lines about a run: size, solver effort, tension, energy budget."""
    corners = np.flatnonzero(dataset.node_point_mass.values > 0)
    # a net without elements is valid: its file has no element dimension
    lines = [
        f"nodes {dataset.sizes['node']}, elements {dataset.sizes.get('element', 0)}, "
        f"records {dataset.sizes['time']} to t = {float(dataset.time[-1]):.4g} s ({dataset.attrs.get('status')})",
        f"steps accepted {dataset.attrs.get('steps_accepted')}, rejected {dataset.attrs.get('steps_rejected')}, "
        f"rhs evaluations {dataset.attrs.get('rhs_evaluations')}, wall time "
        f"{dataset.attrs.get('wall_time_s', float('nan')):.3f} s, CPU time "
        f"{dataset.attrs.get('cpu_time_s', float('nan')):.3f} s",
    ]
    if "tension" in dataset:
        lines.append(f"max tension {float(dataset.tension.max()):.4g} N")
    if len(corners) >= 4:
        xy = dataset.position.isel(node=corners).sel(spatial=["x", "y"]).values
        spans = np.linalg.norm(xy[:, :, None, :] - xy[:, None, :, :], axis=-1).max(axis=(1, 2))
        lines.append(f"largest distance between point masses (plan view): max {spans.max():.4g} m "
                     f"at t = {float(dataset.time[spans.argmax()]):.4g} s, final {spans[-1]:.4g} m")
    lines.extend(entanglement_lines(dataset))
    lines.extend(energy_lines(dataset))
    return "\n".join(lines)


def entanglement_lines(dataset) -> list[str]:
    """The entanglement indexes of a run with contact or the crossing watch
    (docs/contact.md); none for a run without either."""
    lines = []
    if "pairs_in_contact" in dataset:
        time = dataset.time.values
        pairs = dataset.pairs_in_contact.values
        lasting = dataset.lasting_contacts.values
        # the file's comment names the tangle time: "tangle time 0.1 s (&contact tangle_time); ..."
        tau = dataset.lasting_contacts.attrs.get("comment", "tangle time ? s").split(" s ")[0].split()[-1]
        lines.append(f"contact: pairs in contact max {pairs.max()} at t = {time[pairs.argmax()]:.4g} s, final "
                     f"{pairs[-1]}; clusters final {int(dataset.contact_clusters[-1])}; node share max "
                     f"{float(dataset.contact_node_share.max()):.3g}")
        lines.append(f"lasting contacts (unbroken for >= {tau} s): max {lasting.max()}, final {lasting[-1]}; "
                     f"longest contact {float(dataset.longest_contact.max()):.4g} s")
    for name in ("crossings_prevented", "crossings_occurred"):
        if name in dataset:
            counts = dataset[name].values
            first = np.flatnonzero(counts > 0)
            when = f", first in the record at t = {float(dataset.time[first[0]]):.4g} s" if first.size else ""
            kind = name.removeprefix("crossings_")
            lines.append(f"crossings {kind}: {int(counts.sum())} in the run{when}")
    return lines


def energy_lines(dataset) -> list[str]:
    """The energy budget from t = 0 to the last record, as terms that add up:
    what was there and what was supplied (launch input, gravity's work, air's
    work, the orbit frame's work) equals what is left plus what damping took,
    up to the integration error; then the run's energy closure (the one
    measure, docs/output.md)."""
    from .dataset import energy_budget

    def change(name):
        return float(dataset[name][-1] - dataset[name][0]) if name in dataset else 0.0

    start = float(dataset.energy_kinetic[0] + dataset.energy_elastic[0])
    end = float(dataset.energy_kinetic[-1] + dataset.energy_elastic[-1])
    supplied = [("kinetic + elastic at t = 0", start), ("launch input", change("energy_input")),
                ("work by gravity", 0.0 - change("energy_gravity")), ("work by air", change("energy_air"))]
    if dataset.attrs.get("scene") == "orbit" or change("energy_frame") != 0.0:
        supplied.append(("work by the orbit frame", change("energy_frame")))
    total = sum(value for _, value in supplied)
    damped = change("energy_damping")
    unaccounted = total - end - damped
    budget = energy_budget(dataset)
    width = 36

    def row(sign, name, value, digits=".6g"):
        return f"  {sign} {name:<{width}s} {value:>12{digits}}"

    rows = [f"energy budget [J] from t = 0 to {float(dataset.time[-1]):.4g} s:",
            row(" ", supplied[0][0], supplied[0][1])]
    rows += [row("+", name, value) for name, value in supplied[1:]]
    rows += [row("=", "supplied", total), row(" ", "kinetic + elastic at the end", end),
             row("+", "dissipated by damping", damped), row("+", "unaccounted (integration error)", unaccounted, ".3g"),
             f"energy closure {float(budget.energy_closure):.3g} (largest budget drift over the records / largest "
             "kinetic + elastic energy; the file's energy_closure)"]
    return rows


def describe(path) -> str:
    """What ``pynet info`` prints: a trajectory's summary, or what another
    pynet file is (a mesh file, a sweep's or an ensemble's sweep.nc) and its gist."""
    import xarray as xr

    from .dataset import open_dataset
    from .exceptions import InputError, OutputError

    path = Path(os.fsdecode(path))
    if not path.exists():
        raise OutputError(f"info: file '{path}' does not exist")
    try:
        raw = xr.open_dataset(path, engine="netcdf4", decode_times=False, decode_timedelta=False)
    except (OSError, ValueError) as error:
        raise InputError(f"info: '{path}' is not a NetCDF file ({error})") from None
    if "sweep_dimensions" in raw.attrs:  # the parameters under their own names (launch.angle)
        from .sweep import from_file

        raw = from_file(raw)
    with raw:
        if "position" in raw and "node" in raw.sizes and "time" in raw.sizes:
            kind = "trajectory"
        elif "status" in raw and "member" in raw.status.dims:
            return f"{path}: a pynet ensemble (sweep.nc of pynet.ensemble)\n" + _describe_runs(raw, "member")
        elif "status" in raw and "node" not in raw.sizes:
            return f"{path}: a pynet parameter sweep (sweep.nc of pynet.sweep)\n" + _describe_runs(raw, "run")
        elif "node_position" in raw:
            return f"{path}: a pynet mesh file (the input of a case, not a trajectory)\n" + _describe_mesh(raw)
        else:
            raise InputError(f"info: '{path}' is NetCDF but not a pynet file (trajectory, mesh, sweep or "
                             f"ensemble): its variables are {', '.join(map(str, raw.data_vars)) or 'none'}")
    with open_dataset(path) as dataset:
        return f"{path}: a pynet trajectory\n" + summarise(dataset)


def _describe_runs(result, unit: str) -> str:
    """A sweep's or an ensemble's parameters and how many of its runs completed."""
    status = result.status.values.ravel().astype(str)
    completed = int((status == "completed").sum())
    lines = [f"{status.size} {unit}s: {completed} completed, {status.size - completed} failed"]
    if unit == "member" and "ensemble_seed" in result.attrs:
        lines.append(f"seed {result.attrs['ensemble_seed']}, position sd {result.attrs.get('ensemble_position_sd_m')} "
                     f"m, launch perturbed: {result.attrs.get('ensemble_launch_perturbed', 'none')}")
    for dim in result.status.dims:
        for name, coord in result.coords.items():
            if coord.dims == (dim,) and not (unit == "member" and name == "member"):
                values = ", ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in coord.values.tolist())
                lines.append(f"parameter {name}: {values}")
    indexes = [name for name, value in result.data_vars.items() if value.dims == result.status.dims
               and np.issubdtype(value.dtype, np.floating) and name != "wall_time_s"]
    if indexes:
        lines.append(f"indexes per {unit}: {', '.join(indexes)}")
    return "\n".join(lines)


def _describe_mesh(mesh) -> str:
    """A mesh file's node and element counts, masses and what its attributes say of the net."""
    n_node = mesh.sizes.get("node", 0)
    n_element = mesh.sizes.get("element", 0)
    lines = [f"nodes {n_node}, elements {n_element}"]
    if "element_rest_length" in mesh and n_element:
        lines.append(f"total tether length {float(mesh.element_rest_length.sum()):.6g} m")
    if "node_point_mass" in mesh:
        lines.append(f"point masses {int((mesh.node_point_mass > 0).sum())}, "
                     f"{float(mesh.node_point_mass.sum()):.6g} kg in all")
    if "node_hold_group" in mesh:
        hold = mesh.node_hold_group.values
        lines.append(f"nodes free {int((hold == 0).sum())}, stowed {int((hold == -2).sum())}, "
                     f"held until a trigger {int((hold > 0).sum())}, fixed {int((hold == -1).sum())}")
    described = [f"{key} {mesh.attrs[key]}" for key in ("outline", "design_diameter", "grid", "net_mass",
                                                        "launch_scheme") if key in mesh.attrs]
    if described:
        lines.append(", ".join(described))
    return "\n".join(lines)


def _headless() -> None:
    """Figures from the command line go to files: no window needed."""
    import matplotlib

    matplotlib.use("Agg")


def _demo(args) -> int:
    from .plot import net_snapshots

    _headless()
    folder = Path(args.output_dir)
    folder.mkdir(parents=True, exist_ok=True)
    case = default_case()
    case.write(folder, "demo")
    out = folder / "demo.nc"
    print(f"pynet demo: {case.mesh.n_node} nodes, {case.mesh.n_element} elements, scene {case.scene.kind}, "
          f"t_end {case.output.t_end} s -> {out}")
    dataset = case.run(out, overwrite=True, progress=not args.quiet)
    print(summarise(dataset))
    figure = folder / "demo.png"
    net_snapshots(dataset, times=dataset.time.values[[0, 10, 20, 30, 40, 50]], path=figure,
                  title="pynet default case: two-step airdrop of a 14 m hexagonal net")
    print(f"wrote {out} and {figure} (case files: {folder / 'demo.nml'}, {folder / 'demo_mesh.nc'})")
    return 0


def _run(args) -> int:
    from ._core import run_namelist
    from .dataset import open_dataset

    output = args.output or _namelist_output(args.case)
    if not args.quiet:
        print(f"pynet run: {args.case} -> {output or '(the namelist file names none)'}")
    run_namelist(args.case, args.output or "", overwrite=args.overwrite, progress=not args.quiet)
    # as pynet-run: what happened and to which file, then the run's summary
    if not args.quiet and output:
        with open_dataset(output) as dataset:
            print(f"pynet run: {dataset.attrs.get('status')}: {output}")
            print(summarise(dataset))
    return 0


def _equivalent(args) -> int:
    from dataclasses import replace

    from .case import Case
    from .exceptions import InputError
    from .fidelity import equivalent_case

    source = Path(args.case)
    output = Path(args.output) if args.output else source.with_name(f"{source.stem}_h{args.grid:g}.nml")
    if output.suffix != ".nml":
        raise InputError(f"pynet equivalent: the output must be a .nml file, got {str(output)!r}")
    if output.resolve() == source.resolve():
        raise InputError("pynet equivalent: the output would overwrite the case it is made from; give -o")
    case = equivalent_case(Case.from_namelist(source), args.grid)
    case = case.replace(output=replace(case.output, file=f"{output.stem}.nc"))
    path = case.write(output.parent, output.stem)
    net = case.mesh
    print(f"pynet equivalent: {source} -> {path} and {output.stem}_mesh.nc: grid {net.attributes['grid']:.4g} m "
          f"({net.n_node} nodes, {net.n_element} elements), tether diameter {1e3 * net.diameter[0]:.4g} mm, "
          f"damping ratio {case.material.damping_ratio:.4g} (reference: grid "
          f"{net.attributes['equivalent_reference_grid']:.4g} m, damping ratio "
          f"{net.attributes['equivalent_reference_damping_ratio']:.4g})")
    return 0


def _namelist_output(path) -> str:
    """The &output file of a case file ("" if it cannot be read: the run says why)."""
    import f90nml

    try:
        return str(f90nml.read(path).get("output", {}).get("file", "") or "").strip()
    except Exception:  # a namelist f90nml cannot read: the core's error names the problem
        return ""


def _figures(args) -> int:
    from .dataset import open_dataset
    from .plot import paper_figures

    _headless()
    labels = args.labels.split(",") if args.labels else [str(path) for path in args.files]
    if len(labels) != len(args.files):
        print("error: --labels needs one label per file", file=sys.stderr)
        return 2
    runs = {label: open_dataset(path) for label, path in zip(labels, args.files)}
    for path in paper_figures(runs, args.out, args.fraction):
        print(f"wrote {path}")
    return 0


def _info(args) -> int:
    print(describe(args.file))
    return 0


def _value(text: str):
    """A parameter value from the command line: integer, real, logical or string."""
    lowered = text.strip().lower()
    if lowered in ("true", ".true.", "false", ".false."):
        return lowered.strip(".") == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text.strip()


def _grid(items) -> dict:
    grid = {}
    for item in items:
        name, sep, values = item.partition("=")
        if not sep or not name.strip() or not values.strip():
            raise ValueError(f"--grid takes NAME=V1,V2,... (e.g. launch.angle=20,25,30), got {item!r}")
        grid[name.strip()] = [_value(v) for v in values.split(",")]
    return grid


def load_base(spec: str):
    """A sweep's base from the command line: a namelist file (``case.nml``), or
    a function returning a Case (``file.py:function`` or ``module:function``)."""
    import importlib
    import importlib.util

    from .case import Case
    from .exceptions import InputError

    if spec.endswith(".nml"):
        return Case.from_namelist(spec)
    source, sep, function = spec.rpartition(":")
    if not sep or not source or not function:
        raise InputError(f"sweep: the base must be a namelist file (.nml) or 'file.py:function' or "
                         f"'module:function', got {spec!r}")
    if source.endswith(".py"):
        path = Path(source).resolve()
        if not path.is_file():
            raise InputError(f"sweep: cannot open the base's file '{source}'")
        module_name = f"pynet_sweep_base_{path.stem}"
        loader = importlib.util.spec_from_file_location(module_name, path)
        module = importlib.util.module_from_spec(loader)
        sys.modules[module_name] = module
        loader.loader.exec_module(module)
        # the workers cannot import a file by path: ship its functions by value
        import cloudpickle

        cloudpickle.register_pickle_by_value(module)
    else:
        module = importlib.import_module(source)
    if not callable(getattr(module, function, None)):
        raise InputError(f"sweep: '{source}' has no function {function!r}")
    return getattr(module, function)


def _sweep(args) -> int:
    from .sweep import sweep

    try:
        grid = _grid(args.grid)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    result = sweep(load_base(args.base), grid, folder=args.folder, scheduler=args.scheduler,
                   n_workers=args.workers, time_series=args.time_series, progress=not args.quiet)
    shape = " x ".join(str(len(v)) for v in grid.values())
    completed = int((result.status == "completed").sum())
    reused = int(result.reused.sum())
    print(f"pynet sweep: {shape} runs: {completed} completed, {result.status.size - completed} failed, "
          f"{reused} reused from an earlier sweep -> {Path(args.folder) / 'sweep.nc'}")
    columns = [name for name in ("max_projected_area", "opening_time", "effective_time", "max_deployment_radius",
                                 "force_overall_max") if name in result]
    table = result[["status", *columns]].to_dataframe()
    print(table.to_string(float_format=lambda v: f"{v:.4g}"))
    for line in failures(result):
        print(line)
    return 0


def failures(result) -> list[str]:
    """One line per failed run of a sweep or ensemble: its parameters, then its error."""
    lines = []
    dims = result.status.dims
    for index in np.ndindex(result.status.shape):
        point = result[["status", "error"]].isel(dict(zip(dims, index)))
        if str(point.status.item()) == "completed":
            continue
        parameters = ", ".join(f"{name}={point[name].item()!r}" for name in point.coords if point[name].ndim == 0)
        lines.append(f"failed: {parameters}: {point.error.item()}")
    return lines


def _distribution(text: str):
    """NAME=normal:MEAN,SD or NAME=uniform:LOW,HIGH -> (name, scipy.stats frozen distribution)."""
    from scipy import stats

    name, sep, spec = text.partition("=")
    kind, _, numbers = spec.partition(":")
    try:
        a, b = (float(v) for v in numbers.split(","))
    except ValueError:
        a = b = None
    if not sep or kind not in ("normal", "uniform") or a is None or (kind == "normal" and b < 0) \
            or (kind == "uniform" and b < a):
        raise ValueError(f"--launch takes NAME=normal:MEAN,SD (SD >= 0) or NAME=uniform:LOW,HIGH (LOW <= HIGH), "
                         f"e.g. angle=normal:25,0.5; got {text!r}")
    return name.strip(), stats.norm(a, b) if kind == "normal" else stats.uniform(a, b - a)


def _ensemble(args) -> int:
    from .ensemble import Perturbation, ensemble

    try:
        launch = dict(_distribution(item) for item in args.launch or ())
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    perturb = Perturbation(position=args.position, launch=launch)
    result = ensemble(load_base(args.base), args.members, perturb, seed=args.seed, folder=args.folder,
                      scheduler=args.scheduler, n_workers=args.workers, progress=not args.quiet)
    completed = int((result.status == "completed").sum())
    print(f"pynet ensemble: {args.members} members: {completed} completed, {args.members - completed} failed "
          f"(seed {args.seed}, position sd {args.position:g} m) -> {Path(args.folder) / 'sweep.nc'}")
    names = [n for n, v in result.data_vars.items() if v.dims == ("member",) and np.issubdtype(v.dtype, np.floating)
             and n != "wall_time_s" and f"{n}_mean" in result]
    print(f"{'index':<28s} {'units':>6s} {'mean':>11s} {'sd':>11s} {'q05':>11s} {'q50':>11s} {'q95':>11s}")
    for name in names:
        q = result[f"{name}_quantile"]
        print(f"{name:<28s} {result[name].attrs.get('units', ''):>6s} {float(result[f'{name}_mean']):11.4g} "
              f"{float(result[f'{name}_std']):11.4g} {float(q.sel(quantile=0.05)):11.4g} "
              f"{float(q.sel(quantile=0.5)):11.4g} {float(q.sel(quantile=0.95)):11.4g}")
    return 0


def _animate(args) -> int:
    from .animation import animate

    _headless()
    path = animate(args.file, args.output, every=args.every, fps=args.fps, view=args.view,
                   elevation=args.elevation, azimuth=args.azimuth, tension=args.tension,
                   tension_max=args.tension_max, format=args.format, dpi=args.dpi, progress=not args.quiet)
    print(f"wrote {path}")
    return 0


def _export(args) -> int:
    from .paraview import export_paraview

    path = export_paraview(args.file, args.output, format=args.format, every=args.every, progress=not args.quiet)
    print(f"wrote {path} (open it in ParaView)")
    return 0


def _add_picture_commands(commands) -> None:
    """``pynet animate`` and ``pynet export`` (docs/pictures.md)."""
    from .animation import FORMATS, VIEWS
    from .paraview import FORMATS as EXPORT_FORMATS

    movie = commands.add_parser("animate", help="an animation of a run: MP4 (ffmpeg) or GIF")
    movie.add_argument("file", help="trajectory file")
    movie.add_argument("-o", "--output", help="animation file, .mp4 or .gif (default: the run's name, .mp4 "
                                              "where an ffmpeg is found, else .gif)")
    movie.add_argument("--format", choices=FORMATS, help="mp4 or gif (default: the output's suffix)")
    movie.add_argument("--every", type=int, default=1, metavar="N", help="one frame every N records (default 1)")
    movie.add_argument("--fps", type=float, default=10.0, help="frames per second (default 10)")
    movie.add_argument("--view", choices=VIEWS, default="3d",
                       help="3d (perspective), a projection on xy, xz or yz, or plan (along the canister "
                            "axis) (default 3d)")
    movie.add_argument("--elevation", type=float, default=25.0, help="3d view: elevation [deg] (default 25)")
    movie.add_argument("--azimuth", type=float, default=-60.0, help="3d view: azimuth [deg] (default -60)")
    movie.add_argument("--tension", action="store_true", help="colour the elements by tension, with a colour bar")
    movie.add_argument("--tension-max", type=float, metavar="N",
                       help="top of the tension colour scale [N] (default: the largest over the frames)")
    movie.add_argument("--dpi", type=int, default=100, help="pixels per inch (default 100: 800 x 600 in 3d)")
    movie.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    movie.set_defaults(func=_animate)
    export = commands.add_parser("export", help="a run as a ParaView time series (VTU + PVD, or XDMF + HDF5)")
    export.add_argument("file", help="trajectory file")
    export.add_argument("--format", choices=tuple(EXPORT_FORMATS),
                        help="vtu (OUT.pvd + OUT/*.vtu) or xdmf (OUT.xdmf + OUT.h5) (default: the output's "
                             "suffix, else vtu)")
    export.add_argument("-o", "--output", help="main file, .pvd or .xdmf (default: the run's name)")
    export.add_argument("--every", type=int, default=1, metavar="N", help="every N-th record (default 1)")
    export.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    export.set_defaults(func=_export)


def main(argv=None) -> int:
    from . import __version__, threads
    from .exceptions import PynetError

    omp = threads()
    core = (f"OpenMP, {omp['threads']} threads, bind {omp['proc_bind']}" if omp["openmp"] else "no OpenMP")
    parser = argparse.ArgumentParser(prog="pynet", description="space-net deployment simulator")
    parser.add_argument("--version", action="version", version=f"pynet {__version__} ({core})")
    commands = parser.add_subparsers(dest="command", required=True)
    demo = commands.add_parser("demo", help="run the default case: summary, NetCDF file, figure")
    demo.add_argument("--output-dir", default="pynet-demo", help="folder for the files (default pynet-demo)")
    demo.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    demo.set_defaults(func=_demo)
    run = commands.add_parser("run", help="run a namelist case in-process (same as pynet-run)")
    run.add_argument("case", help="namelist file")
    run.add_argument("-o", "--output", help="output file (default: the namelist's &output file)")
    run.add_argument("--overwrite", action="store_true", help="replace an existing output file")
    run.add_argument("-q", "--quiet", action="store_true", help="no progress bar and no summary (as pynet-run)")
    run.set_defaults(func=_run)
    figures = commands.add_parser("figures", help="the paper's figures (9-11, 14-21) from a set of runs")
    figures.add_argument("files", nargs="+", help="trajectory files")
    figures.add_argument("--labels", help="comma-separated labels, one per file (default: the file names)")
    figures.add_argument("--out", default="figures", help="folder for the PNG files (default figures)")
    figures.add_argument("--fraction", type=float, default=None,
                         help="effective-deployment threshold, fraction of the design area (default 0.5)")
    figures.set_defaults(func=_figures)
    info = commands.add_parser("info", help="summarise a trajectory file (or say what a mesh file or sweep.nc holds)")
    info.add_argument("file")
    info.set_defaults(func=_info)
    sweeper = commands.add_parser("sweep", help="run a case over a grid of parameters on Dask (docs/sweeps.md)")
    sweeper.add_argument("base", help="namelist file (.nml), or file.py:function / module:function returning a Case")
    sweeper.add_argument("--grid", action="append", required=True, metavar="NAME=V1,V2,...",
                         help="a swept parameter and its values (repeat for more): a Case field such as "
                              "solver.rtol, launch.angle, or a keyword of the base function")
    sweeper.add_argument("--folder", required=True, help="folder of the run files and sweep.nc (a restart reuses it)")
    sweeper.add_argument("--scheduler", help="address of a running Dask scheduler (default: a local cluster)")
    sweeper.add_argument("--workers", type=int, help="process workers of the local cluster (default: one per core)")
    sweeper.add_argument("--time-series", action="store_true", help="keep every index over time in sweep.nc")
    sweeper.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    sweeper.set_defaults(func=_sweep)
    members = commands.add_parser("ensemble", help="run n perturbed members of a case on Dask (docs/ensembles.md)")
    members.add_argument("base", help="namelist file (.nml), or file.py:function / module:function returning a Case")
    members.add_argument("-n", "--members", type=int, required=True, help="number of members (>= 2)")
    members.add_argument("--position", type=float, default=1e-3,
                         help="sd of the normal displacement of each free/stowed node coordinate [m] (default 1e-3)")
    members.add_argument("--launch", action="append", metavar="NAME=normal:MEAN,SD",
                         help="a perturbed launch field and its distribution (normal:MEAN,SD or uniform:LOW,HIGH); "
                              "the base must be a function returning a Case with a launch")
    members.add_argument("--seed", type=int, default=0, help="seed of the members' perturbations (default 0)")
    members.add_argument("--folder", required=True, help="folder of the member files and sweep.nc")
    members.add_argument("--scheduler", help="address of a running Dask scheduler (default: a local cluster)")
    members.add_argument("--workers", type=int, help="process workers of the local cluster (default: one per core)")
    members.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    members.set_defaults(func=_ensemble)
    equivalent = commands.add_parser("equivalent", help="write a case on the equivalent coarser (or finer) net "
                                                        "(docs/fidelity.md)")
    equivalent.add_argument("case", help="namelist file of a case on a rhombic net with a launch")
    equivalent.add_argument("--grid", type=float, required=True, help="grid of the equivalent net [m]")
    equivalent.add_argument("-o", "--output", help="namelist to write (default: CASE_hGRID.nml beside the case); "
                                                   "its mesh goes beside it as NAME_mesh.nc")
    equivalent.set_defaults(func=_equivalent)
    _add_picture_commands(commands)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (PynetError, OSError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as error:
        print("interrupted: the output file was closed with every record written so far", file=sys.stderr)
        return 128 + int(getattr(error, "signum", 2))  # 130 for Ctrl-C, 143 for SIGTERM, as a shell reports
