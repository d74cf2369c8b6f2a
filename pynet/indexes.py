"""The paper's deployment indexes (§4.4, §5; Figs 9–21) on a run's Dataset.

Every function takes the Dataset of a run (`pynet.open_dataset`, `Case.run`)
and returns xarray objects with ``units`` and ``long_name``. The same
functions are reachable as an accessor: ``ds.pynet.projected_area()``.

Geometry conventions (docs/indexes.md):
- the canister axis a_hat is the file's ``canister_axis`` attribute (the
  launch sets it; default straight down); "horizontal" means projected on the
  plane normal to a_hat, "vertical" along a_hat;
- the bullets are the nodes of ``corner_nodes`` (in corner order); without
  that attribute, the nodes that carry a point mass, in index order, except
  ``centre_node``;
- the design diameter D_d is the ``design_diameter`` attribute (corner to
  opposite corner; the triangle's circumscribed diameter), the design area
  that of the regular N-gon inscribed in it.
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

__all__ = [
    "canister_axis", "bullet_nodes", "horizontal_distance", "vertical_descent", "deployment_radius",
    "internal_diameter", "external_diameter", "projected_area", "design_area", "opening",
    "effective_deployment", "internal_force", "energy_attenuation", "entanglement", "summary", "time_series",
    "DEFAULT_EFFECTIVE_FRACTION", "ENTANGLEMENT_VARIABLES",
]

#: the per-record entanglement indexes a trajectory file may hold
#: (docs/contact.md): the first five with contact on, one of the crossing
#: counts with contact (prevented) or with the crossing watch (occurred)
ENTANGLEMENT_VARIABLES = ("pairs_in_contact", "contact_clusters", "contact_node_share", "lasting_contacts",
                          "longest_contact", "crossings_prevented", "crossings_occurred")
_CROSSINGS = ("crossings_prevented", "crossings_occurred")

#: the net counts as effectively deployed while its projected area is at least
#: this fraction of the design area (a net spanning half its design mouth still
#: closes over a target of its design size's order; the paper gives no number)
DEFAULT_EFFECTIVE_FRACTION = 0.5


def _attrs(data, units, long_name, **extra):
    data.attrs = {"units": units, "long_name": long_name, **extra}
    return data


def canister_axis(ds: xr.Dataset) -> np.ndarray:
    """Unit canister axis a_hat from the file (default (0, 0, -1), straight down)."""
    axis = np.asarray(ds.attrs.get("canister_axis", (0.0, 0.0, -1.0)), dtype=float).reshape(3)
    return axis / np.linalg.norm(axis)


def bullet_nodes(ds: xr.Dataset) -> np.ndarray:
    """Indices of the bullet nodes, in corner order."""
    if "corner_nodes" in ds.attrs:
        return np.atleast_1d(np.asarray(ds.attrs["corner_nodes"], dtype=int))
    heavy = np.flatnonzero(ds.node_point_mass.values > 0)
    centre = int(ds.attrs.get("centre_node", -1))
    return heavy[heavy != centre]


def _plane_basis(axis):
    seed = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = seed - seed.dot(axis) * axis
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(axis, e1)


def _projected(ds, nodes=None) -> xr.DataArray:
    """Positions projected on the plane normal to the axis: (time, node, plane) [m]."""
    axis = canister_axis(ds)
    e1, e2 = _plane_basis(axis)
    position = ds.position if nodes is None else ds.position.isel(node=nodes)
    basis = xr.DataArray(np.stack([e1, e2]), dims=("plane", "spatial"), coords={"plane": ["u", "w"],
                                                                                "spatial": ["x", "y", "z"]})
    return xr.dot(position, basis, dim="spatial")


def horizontal_distance(ds: xr.Dataset) -> xr.DataArray:
    """D_h(t): horizontal distance between diagonal (opposite) bullets, the
    mean over the N/2 diagonals [m]. With an odd bullet count there is no
    opposite bullet: twice the mean horizontal distance of the bullets from
    their centroid (which equals the diagonal for a regular even polygon)."""
    bullets = bullet_nodes(ds)
    xy = _projected(ds, bullets)
    count = len(bullets)
    if count % 2 == 0:
        half = count // 2
        gap = xy.isel(node=slice(0, half)).values - xy.isel(node=slice(half, count)).values
        value = np.linalg.norm(gap, axis=-1).mean(axis=1)
    else:
        centroid = xy.mean("node")
        value = 2.0 * np.linalg.norm((xy - centroid).values, axis=-1).mean(axis=1)
    return _attrs(xr.DataArray(value, dims="time", coords={"time": ds.time}, name="D_h"), "m",
                  "horizontal distance between diagonal bullets")


def vertical_descent(ds: xr.Dataset) -> xr.DataArray:
    """D_v(t): mean displacement of the bullets along the canister axis since t = 0 [m]."""
    axis = xr.DataArray(canister_axis(ds), dims="spatial", coords={"spatial": ["x", "y", "z"]})
    along = xr.dot(ds.position.isel(node=bullet_nodes(ds)), axis, dim="spatial")
    value = (along - along.isel(time=0)).mean("node")
    return _attrs(value.rename("D_v"), "m", "descent of the bullets along the canister axis")


def deployment_radius(ds: xr.Dataset) -> xr.DataArray:
    """Deployment radius(t): mean horizontal distance of the bullets from their centroid [m]."""
    xy = _projected(ds, bullet_nodes(ds))
    value = np.linalg.norm((xy - xy.mean("node")).values, axis=-1).mean(axis=1)
    return _attrs(xr.DataArray(value, dims="time", coords={"time": ds.time}, name="deployment_radius"), "m",
                  "mean horizontal distance of the bullets from their centroid")


def _bullet_polygon(ds):
    """Projected bullet polygon (time, corner, 2), corners ordered by angle about the centroid."""
    xy = _projected(ds, bullet_nodes(ds)).values
    centred = xy - xy.mean(axis=1, keepdims=True)
    order = np.argsort(np.arctan2(centred[..., 1], centred[..., 0]), axis=1)
    return np.take_along_axis(centred, order[..., None], axis=1)


def internal_diameter(ds: xr.Dataset) -> xr.DataArray:
    """Internal diameter(t): twice the distance from the bullets' centroid to the
    nearest edge of the bullets' polygon (the inscribed circle, for a regular
    polygon) [m]. Design value: D_d cos(pi/N)."""
    polygon = _bullet_polygon(ds)
    a, b = polygon, np.roll(polygon, -1, axis=1)
    edge = b - a
    # distance from the origin (the centroid) to the line through a and b
    cross = np.abs(a[..., 0] * edge[..., 1] - a[..., 1] * edge[..., 0])
    distance = cross / np.maximum(np.linalg.norm(edge, axis=-1), 1e-300)
    return _attrs(xr.DataArray(2.0 * distance.min(axis=1), dims="time", coords={"time": ds.time},
                               name="internal_diameter"), "m",
                  "diameter of the circle inscribed in the bullets' polygon")


def external_diameter(ds: xr.Dataset) -> xr.DataArray:
    """External diameter(t): twice the largest distance of a bullet from the
    bullets' centroid (the circumscribed circle) [m]. Design value: D_d."""
    polygon = _bullet_polygon(ds)
    value = 2.0 * np.linalg.norm(polygon, axis=-1).max(axis=1)
    return _attrs(xr.DataArray(value, dims="time", coords={"time": ds.time}, name="external_diameter"), "m",
                  "diameter of the circle circumscribing the bullets' polygon")


def _hull_area(points: np.ndarray) -> float:
    """Area of the convex hull of 2-D points (monotone chain + shoelace)."""
    points = np.unique(points, axis=0)
    if len(points) < 3:
        return 0.0
    order = np.lexsort((points[:, 1], points[:, 0]))
    points = points[order]

    def chain(sequence):
        hull = []
        for p in sequence:
            while len(hull) >= 2 and (
                    (hull[-1][0] - hull[-2][0]) * (p[1] - hull[-2][1])
                    - (hull[-1][1] - hull[-2][1]) * (p[0] - hull[-2][0])) <= 0:
                hull.pop()
            hull.append(p)
        return hull

    lower, upper = chain(points), chain(points[::-1])
    hull = np.array(lower[:-1] + upper[:-1])
    x, y = hull[:, 0], hull[:, 1]
    return 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def projected_area(ds: xr.Dataset) -> xr.DataArray:
    """Projected area(t): area of the convex hull of all net nodes projected on
    the plane normal to the canister axis [m^2]. The hull counts the net's
    outline as taut even where it sags inward between bullets, so it bounds the
    area the net covers from above; for a deployed net the two differ by the
    sag of the edges."""
    try:
        from scipy.spatial import ConvexHull, QhullError

        def area(points):
            try:
                return float(ConvexHull(points).volume) if len(points) >= 3 else 0.0
            except QhullError:  # all nodes on a line or a point (seen edge-on): zero area
                return _hull_area(points)
    except ImportError:  # scipy is a dependency; the fallback keeps this module usable alone
        area = _hull_area
    xy = _projected(ds).values
    value = np.array([area(frame) for frame in xy])
    return _attrs(xr.DataArray(value, dims="time", coords={"time": ds.time}, name="projected_area"), "m2",
                  "area of the convex hull of the net projected normal to the canister axis")


def design_area(ds: xr.Dataset) -> float:
    """Area of the design outline: the regular N-gon with circumscribed diameter D_d [m^2]."""
    corners = int(ds.attrs.get("corners", len(bullet_nodes(ds))))
    radius = 0.5 * float(ds.attrs["design_diameter"])
    return 0.5 * corners * radius**2 * math.sin(2 * math.pi / corners)


def opening(ds: xr.Dataset, area: xr.DataArray | None = None) -> xr.Dataset:
    """Maximum projected area and the opening time (time to reach it)."""
    area = projected_area(ds) if area is None else area
    k = int(area.argmax("time"))
    out = xr.Dataset({"max_projected_area": area.isel(time=k, drop=True),
                      "opening_time": ds.time.isel(time=k, drop=True)})
    _attrs(out.max_projected_area, "m2", "largest projected area")
    _attrs(out.opening_time, "s", "time to the largest projected area")
    return out


def effective_deployment(ds: xr.Dataset, fraction: float = DEFAULT_EFFECTIVE_FRACTION,
                         area: xr.DataArray | None = None) -> xr.Dataset:
    """Effective time and effective distance: how long, and how far along the
    axis the net centre travels, while the projected area is at least
    ``fraction`` of the design area. Intervals between records are counted
    by linear interpolation of the area at the threshold crossings."""
    if not 0 < fraction <= 1.5:
        raise ValueError(f"effective_deployment: fraction must be in (0, 1.5], got {fraction!r}")
    area = projected_area(ds) if area is None else area
    threshold = fraction * design_area(ds)
    t = ds.time.values
    a = area.values - threshold
    centre = int(ds.attrs.get("centre_node", 0))
    axis = canister_axis(ds)
    s = ds.position.isel(node=centre).values @ axis
    effective_time = 0.0
    effective_distance = 0.0
    for k in range(len(t) - 1):
        a0, a1 = a[k], a[k + 1]
        if a0 < 0 and a1 < 0:
            continue
        # the part of [t_k, t_k+1] where the (linear) area is above the threshold
        lo, hi = 0.0, 1.0
        if a0 < 0:
            lo = a0 / (a0 - a1)
        if a1 < 0:
            hi = a0 / (a0 - a1)
        effective_time += (hi - lo) * (t[k + 1] - t[k])
        effective_distance += abs((hi - lo) * (s[k + 1] - s[k]))
    out = xr.Dataset({"effective_time": xr.DataArray(effective_time),
                      "effective_distance": xr.DataArray(effective_distance)})
    _attrs(out.effective_time, "s", "time with the projected area above the threshold",
           threshold_fraction=fraction)
    _attrs(out.effective_distance, "m", "distance travelled by the net centre along the axis meanwhile",
           threshold_fraction=fraction)
    out.attrs["threshold_area_m2"] = threshold
    return out


def internal_force(ds: xr.Dataset) -> xr.Dataset:
    """Internal force over elements: maximum, mean and variance of the tension,
    as functions of time and overall (over all records and elements)."""
    tension = ds.tension
    out = xr.Dataset({
        "max": tension.max("element"), "mean": tension.mean("element"), "variance": tension.var("element"),
    })
    _attrs(out["max"], "N", "largest element tension")
    _attrs(out["mean"], "N", "mean element tension")
    _attrs(out["variance"], "N2", "variance of element tension over elements")
    out["overall_max"] = _attrs(tension.max(), "N", "largest tension over the run")
    out["overall_mean"] = _attrs(tension.mean(), "N", "mean tension over elements and records")
    out["overall_variance"] = _attrs(tension.var(), "N2", "variance of tension over elements and records")
    return out


def energy_attenuation(ds: xr.Dataset) -> xr.DataArray:
    """Energy attenuation(t): the share of the energy supplied that has been
    dissipated [-]: ``(damping(t) - air(t)) / supplied(t)``, with supplied =
    the initial kinetic + elastic energy + the launch triggers' input (the
    bullets of a two-step launch, counted from t = 0) + the work gravity and
    the orbit frame have done since t = 0. What is not dissipated is the
    kinetic + elastic energy left, so it lies in [0, 1] when the budget closes.
    """
    supplied = (ds.energy_kinetic + ds.energy_elastic).isel(time=0) \
        - (ds.energy_gravity - ds.energy_gravity.isel(time=0))
    if "energy_input" in ds:
        supplied = supplied + ds.energy_input.isel(time=-1)
    if "energy_frame" in ds:
        supplied = supplied + ds.energy_frame
    value = (ds.energy_damping - ds.energy_air) / supplied
    return _attrs(value.rename("energy_attenuation"), "1",
                  "energy dissipated by damping and air, relative to the energy supplied")


def entanglement(ds: xr.Dataset) -> xr.Dataset:
    """The entanglement indexes over ``time`` as the file holds them
    (docs/contact.md): pairs in contact, contact clusters, their node share,
    lasting contacts and the longest contact (contact on), and the crossings
    of each interval between records (``crossings_prevented`` with contact,
    ``crossings_occurred`` with the crossing watch), with their running sum
    ``<name>_cumulative`` since t = 0. A run with neither has none: the
    error says how to ask for them."""
    present = [name for name in ENTANGLEMENT_VARIABLES if name in ds]
    if not present:
        raise ValueError("this run has no entanglement indexes: switch contact on (pynet.Contact(enabled=True), "
                         "&contact enabled = .true.) or watch crossings (pynet.Output(crossings=True), "
                         "&output crossings = .true.)")
    out = ds[present].reset_coords(drop=True)
    for name in _CROSSINGS:
        if name in out:
            kind = name.removeprefix("crossings_")
            out[f"{name}_cumulative"] = _attrs(out[name].cumsum("time"), "1",
                                               f"crossings {kind} since t = 0")
    return out


def _entanglement_summary(ds: xr.Dataset) -> dict:
    """The scalar entanglement indexes of a run (only those its file can give)."""
    out = {}
    if "pairs_in_contact" in ds:
        pairs, clusters, lasting = ds.pairs_in_contact, ds.contact_clusters, ds.lasting_contacts
        out["max_pairs_in_contact"] = _attrs(pairs.max().astype(float), "1", "most element pairs in contact")
        out["final_pairs_in_contact"] = _attrs(pairs.isel(time=-1).astype(float), "1",
                                               "element pairs in contact at the last record")
        out["max_contact_clusters"] = _attrs(clusters.max().astype(float), "1", "most contact clusters")
        out["final_contact_clusters"] = _attrs(clusters.isel(time=-1).astype(float), "1",
                                               "contact clusters at the last record")
        out["max_contact_node_share"] = _attrs(ds.contact_node_share.max(), "1",
                                               "largest share of the nodes in contact clusters")
        out["max_lasting_contacts"] = _attrs(lasting.max().astype(float), "1",
                                             "most pairs in contact without a break for the tangle time")
        out["final_lasting_contacts"] = _attrs(lasting.isel(time=-1).astype(float), "1",
                                               "lasting tangles at the last record")
        out["max_longest_contact"] = _attrs(ds.longest_contact.max(), "s", "longest unbroken contact of the run")
    for name in _CROSSINGS:
        if name in ds:
            kind = name.removeprefix("crossings_")
            counts = ds[name].values
            out[f"{name}_total"] = _attrs(xr.DataArray(float(counts.sum())), "1", f"crossings {kind} in the run")
            first = np.flatnonzero(counts > 0)
            out[f"first_crossing_{kind}_time"] = _attrs(
                xr.DataArray(float(ds.time[first[0]]) if first.size else math.nan), "s",
                f"time of the first record whose interval had a crossing {kind} (NaN: none)")
    return {name: value.reset_coords(drop=True) if hasattr(value, "reset_coords") else value
            for name, value in out.items()}


def summary(ds: xr.Dataset, fraction: float = DEFAULT_EFFECTIVE_FRACTION) -> xr.Dataset:
    """Every scalar index of a run in one Dataset (for tables and sweeps).

    A net of the user's own (a ``pynet.Mesh``, not ``rhombic_net``) has no
    design diameter: the indexes that need the design area (effective time
    and distance, the design area) are NaN, and the attribute ``note`` says
    why; likewise the bullet indexes of a net with fewer than two bullets.
    Every other index is computed."""
    notes = []
    area = projected_area(ds)
    force = internal_force(ds) if "tension" in ds else None
    parts = [opening(ds, area)]
    if "design_diameter" in ds.attrs:
        parts.append(effective_deployment(ds, fraction, area))
    else:
        notes.append("no design_diameter attribute (a net not made by pynet.rhombic_net): effective_time, "
                     "effective_distance and design_area need the design area and are NaN")
    out = xr.merge(parts)
    if "design_diameter" not in ds.attrs:
        out["effective_time"] = _attrs(xr.DataArray(math.nan), "s", "time with the projected area above the "
                                       "threshold (needs the design diameter)", threshold_fraction=fraction)
        out["effective_distance"] = _attrs(xr.DataArray(math.nan), "m", "distance travelled by the net centre "
                                           "along the axis meanwhile (needs the design diameter)",
                                           threshold_fraction=fraction)
    bullet_indexes = {"max_D_h": (horizontal_distance, "m", "largest D_h"),
                      "max_internal_diameter": (internal_diameter, "m", "largest internal diameter"),
                      "max_external_diameter": (external_diameter, "m", "largest external diameter"),
                      "max_deployment_radius": (deployment_radius, "m", "largest deployment radius")}
    enough_bullets = len(bullet_nodes(ds)) >= 2
    if not enough_bullets:
        notes.append("fewer than two bullets (nodes with a point mass, or corner_nodes): the D_h, diameter and "
                     "deployment radius indexes are NaN")
    for name, (index, units, long_name) in bullet_indexes.items():
        value = index(ds).max() if enough_bullets else xr.DataArray(math.nan)
        out[name] = _attrs(value, units, long_name)
    if force is not None:
        for name in ("overall_max", "overall_mean", "overall_variance"):
            out[f"force_{name}"] = force[name]
    out["final_energy_attenuation"] = energy_attenuation(ds).isel(time=-1, drop=True)
    design = design_area(ds) if "design_diameter" in ds.attrs else math.nan
    out["design_area"] = _attrs(xr.DataArray(design), "m2", "area of the design outline")
    # with contact or the crossing watch: the entanglement indexes (docs/contact.md)
    for name, value in _entanglement_summary(ds).items():
        out[name] = value
    if notes:
        out.attrs["note"] = "; ".join(notes)
    return out


def time_series(ds: xr.Dataset) -> xr.Dataset:
    """Every index that is a function of time, in one Dataset over ``time``
    (the curves of Figs 9-11, 14-15, 18-21; for sweeps and ensembles)."""
    bullet_series = {"D_h": horizontal_distance, "D_v": vertical_descent, "deployment_radius": deployment_radius,
                     "internal_diameter": internal_diameter, "external_diameter": external_diameter}
    if len(bullet_nodes(ds)) >= 2:
        series = {name: index(ds) for name, index in bullet_series.items()}
    else:
        # as in summary: a net with fewer than two bullets has NaN bullet indexes
        series = {name: _attrs(xr.DataArray(np.full(ds.sizes["time"], math.nan), dims="time",
                                            coords={"time": ds.time}), "m", f"{name} (needs two bullets)")
                  for name in bullet_series}
    out = xr.Dataset({**series, "projected_area": projected_area(ds), "energy_attenuation": energy_attenuation(ds)})
    if "tension" in ds:
        force = internal_force(ds)
        for name in ("max", "mean", "variance"):
            out[f"force_{name}"] = force[name]
    if any(name in ds for name in ENTANGLEMENT_VARIABLES):
        tangle = entanglement(ds)
        for name in tangle.data_vars:
            out[name] = tangle[name].astype(float)
    return out.reset_coords(drop=True)


@xr.register_dataset_accessor("pynet")
class PynetAccessor:
    """``ds.pynet.<index>()``: the functions of pynet.indexes on this Dataset;
    ``ds.pynet.animate()`` and ``ds.pynet.to_paraview()`` write its pictures."""

    def __init__(self, dataset: xr.Dataset):
        self._ds = dataset

    def __getattr__(self, name):
        if name in __all__ and callable(globals()[name]):
            function = globals()[name]
            return lambda *args, **kwargs: function(self._ds, *args, **kwargs)
        raise AttributeError(f"ds.pynet has no index {name!r}; indexes: {', '.join(__all__)}")

    def __dir__(self):
        return [name for name in __all__ if callable(globals()[name])] + ["animate", "to_paraview"]

    def animate(self, path=None, **options):
        """Write an animation of this run; return its path (``pynet.animate``)."""
        from .animation import animate

        return animate(self._ds, path, **options)

    def to_paraview(self, path=None, **options):
        """Write this run as a ParaView time series; return its path (``pynet.export_paraview``)."""
        from .paraview import export_paraview

        return export_paraview(self._ds, path, **options)
