"""A run as a time series ParaView opens: the net as lines, one step per record.

Two layouts (docs/pictures.md):

- ``vtu``: ``OUT.pvd``, a VTK collection naming one ``.vtu`` file per record
  (written by meshio) in the folder ``OUT/``, each with its time;
- ``xdmf``: ``OUT.xdmf`` (XDMF 3, a temporal collection of grids) with its
  data in ``OUT.h5``.

Each step holds the nodes' positions [m] and the elements as two-node lines
(``element_node``); point data ``velocity`` [m/s] (when the file has it),
``node_mass`` and ``point_mass`` [kg]; cell data ``tension`` [N]. A net
without elements is written as vertices. Values are float64, as in the file.

meshio's own XDMF time-series writer is not used: it writes the geometry once
for every step (a moving net needs its positions per step) and puts the HDF5
file in the working folder, not beside the XDMF file. The XDMF written here
keeps the layout meshio's reader (``meshio.xdmf.TimeSeriesReader``) reads.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from .animation import default_path, trajectory
from .exceptions import InputError

__all__ = ["export_paraview", "FORMATS"]

#: export layouts and the suffix of their main file
FORMATS = {"vtu": ".pvd", "xdmf": ".xdmf"}
_SUFFIXES = {".pvd": "vtu", ".xdmf": "xdmf", ".xmf": "xdmf"}


def _steps(dataset, every):
    """Per record: (index, time, positions, point data, cell data)."""
    static = {"node_mass": dataset.node_mass.values, "point_mass": dataset.node_point_mass.values}
    for record in range(0, dataset.sizes["time"], every):
        at = dataset.isel(time=record)
        point = {}
        if "velocity" in dataset:
            point["velocity"] = at.velocity.values
        point.update(static)
        cell = {"tension": at.tension.values} if "tension" in dataset else {}
        yield record, float(at.time), at.position.values, point, cell


def _cells(dataset):
    """meshio cell type and connectivity: the elements as lines, or the nodes as vertices."""
    if "element_node" in dataset and dataset.sizes.get("element", 0) > 0:
        return "line", dataset.element_node.transpose("element", "end").values.astype(np.int64)
    return "vertex", np.arange(dataset.sizes["node"], dtype=np.int64)[:, None]


def _write_vtu(dataset, path, every, bar):
    import meshio

    kind, connectivity = _cells(dataset)
    folder = path.with_suffix("")
    folder.mkdir(parents=True, exist_ok=True)
    # records of an earlier, longer export would stay in the collection's folder
    for stale in folder.glob(f"{folder.name}_*.vtu"):
        stale.unlink()
    collection = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
    datasets = ET.SubElement(collection, "Collection")
    for record, time, position, point, cell in bar(_steps(dataset, every)):
        name = f"{folder.name}_{record:06d}.vtu"
        cell_data = {key: [value] for key, value in cell.items()} if kind == "line" else {}
        meshio.write(folder / name, meshio.Mesh(position, [(kind, connectivity)], point_data=point,
                                                cell_data=cell_data), file_format="vtu")
        # repr gives the shortest text that reads back as the same float
        ET.SubElement(datasets, "DataSet", timestep=repr(time), group="", part="0", file=f"{folder.name}/{name}")
    ET.indent(collection)
    ET.ElementTree(collection).write(path, xml_declaration=True, encoding="utf-8")


def _data_item(parent, h5name, group, array):
    kind = {"f": "Float", "i": "Int", "u": "UInt"}[array.dtype.kind]
    item = ET.SubElement(parent, "DataItem", Dimensions=" ".join(map(str, array.shape)), NumberType=kind,
                         Precision=str(array.dtype.itemsize), Format="HDF")
    item.text = f"{h5name}:{group}"


def _write_xdmf(dataset, path, every, bar):
    import h5py

    kind, connectivity = _cells(dataset)
    h5path = path.with_suffix(".h5")
    root = ET.Element("Xdmf", Version="3.0")
    domain = ET.SubElement(root, "Domain")
    series = ET.SubElement(domain, "Grid", Name="net", GridType="Collection", CollectionType="Temporal")
    with h5py.File(h5path, "w") as h5:
        h5["connectivity"] = connectivity
        written = set()
        for record, time, position, point, cell in bar(_steps(dataset, every)):
            grid = ET.SubElement(series, "Grid", Name=f"record {record}", GridType="Uniform")
            ET.SubElement(grid, "Time", Value=repr(time))
            if kind == "line":
                topology = ET.SubElement(grid, "Topology", TopologyType="Polyline", NodesPerElement="2",
                                         NumberOfElements=str(len(connectivity)))
            else:
                topology = ET.SubElement(grid, "Topology", TopologyType="Polyvertex", NodesPerElement="1",
                                         NumberOfElements=str(len(connectivity)))
            _data_item(topology, h5path.name, "/connectivity", connectivity)
            geometry = ET.SubElement(grid, "Geometry", GeometryType="XYZ")
            h5[f"position/{record:06d}"] = position
            _data_item(geometry, h5path.name, f"/position/{record:06d}", position)
            centred = [("Node", point)] + ([("Cell", cell)] if kind == "line" else [])
            for centre, values in centred:
                for name, value in values.items():
                    if name in ("node_mass", "point_mass"):
                        group = f"/{name}"  # the same every step: stored once
                        if name not in written:
                            h5[group] = value
                            written.add(name)
                    else:
                        group = f"/{name}/{record:06d}"
                        h5[group] = value
                    attribute = ET.SubElement(grid, "Attribute", Name=name, Center=centre,
                                              AttributeType="Vector" if value.ndim == 2 else "Scalar")
                    _data_item(attribute, h5path.name, group, value)
    ET.indent(root)
    ET.ElementTree(root).write(path, xml_declaration=True, encoding="utf-8")


def export_paraview(dataset, path=None, *, format: str | None = None, every: int = 1,
                    progress: bool = True) -> Path:
    """Write a run as a ParaView time series; return the path of the file to open.

    ``dataset`` is a run's Dataset or the path of its NetCDF file. ``format``
    is ``'vtu'`` (``.pvd`` + one ``.vtu`` per record in a folder of the same
    name) or ``'xdmf'`` (``.xdmf`` + ``.h5``); it defaults to the suffix of
    ``path``, else ``'vtu'``. ``path`` defaults to the run's file name with
    the format's suffix. ``every`` keeps every n-th record.
    """
    from tqdm.auto import tqdm

    dataset = trajectory(dataset, "export")
    if format is not None and format not in FORMATS:
        raise InputError(f"export: format must be one of {', '.join(map(repr, FORMATS))}, got {format!r}")
    if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
        raise InputError(f"export: every must be an integer >= 1, got {every!r}")
    if path is None:
        format = format or "vtu"
        path = default_path(dataset, FORMATS[format], "export")
    path = Path(path)
    implied = _SUFFIXES.get(path.suffix.lower())
    if format is None:
        format = implied or "vtu"
    if implied is None:
        path = path.with_name(path.name + FORMATS[format])
    elif implied != format:
        raise InputError(f"export: format {format!r} writes a {FORMATS[format]} file, not '{path.name}'")
    path.parent.mkdir(parents=True, exist_ok=True)
    records = -(-dataset.sizes["time"] // int(every))

    def bar(steps):
        return tqdm(steps, total=records, desc=f"export {path.name}", unit="record", disable=not progress)

    (_write_vtu if format == "vtu" else _write_xdmf)(dataset, path, int(every), bar)
    return path
