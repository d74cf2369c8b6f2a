"""Ensembles: the intrinsic spread of a deployment, and numerical error measured against it.

A stowed net's deployment is chaotic in its details (SPEC §7): one
trajectory is one sample. ``pynet.ensemble(case, n, perturb)`` runs ``n``
members that differ by seeded perturbations, on the Dask sweep machinery
(one task and one file per member, restartable: docs/sweeps.md), and
returns every index with a ``member`` dimension plus its mean, standard
deviation and quantiles over the members (docs/ensembles.md).

Member ``k`` of seed ``s`` draws from ``numpy.random.default_rng([s, k])``:
first one value of each perturbed launch parameter (in the order of their
names), then a normal displacement of standard deviation
``Perturbation.position`` [m] for each coordinate of every node. The
displacement is applied to the nodes that move from the start (free and
stowed: the folded net and the cap); nodes held until a trigger (the
bullets of a two-step launch) or for the whole run keep their positions. A
member is the same case whatever ``n`` is and whichever worker runs it.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field

import numpy as np
import xarray as xr

from .case import Case, Solver
from .exceptions import InputError
from .mesh import HOLD_FREE, HOLD_STOWED

__all__ = ["Perturbation", "ensemble", "member_case", "statistics", "error_against_spread", "distribution_verdict",
           "recommend", "DEFAULT_QUANTILES"]

#: sweep variables that describe the task, not the deployment: no statistics
_BOOKKEEPING = ("wall_time_s", "cpu_time_s", "steps_rejected_total")
#: quantiles reported over the members
DEFAULT_QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95)


def _draw(distribution, rng):
    """One value: a scipy.stats frozen distribution (``rvs``) or a function of the generator."""
    if hasattr(distribution, "rvs"):
        return float(distribution.rvs(random_state=rng))
    return float(distribution(rng))


@dataclass(frozen=True)
class Perturbation:
    """What differs between members.

    ``position``: standard deviation [m] of the normal displacement of each
    coordinate of every free or stowed node's initial position.
    ``launch``: launch field -> distribution of its value (a
    ``scipy.stats`` frozen distribution, e.g. ``scipy.stats.norm(25, 0.5)``,
    or a function ``rng -> value``), e.g. ``angle``, ``speed`` (one step),
    ``bullet_speed``, ``cap_speed``, ``ignition_length`` (two step).
    """

    position: float = 1.0e-3
    launch: dict = field(default_factory=dict)

    def __post_init__(self):
        if not (isinstance(self.position, (int, float, np.integer, np.floating)) and not isinstance(self.position, bool)
                and math.isfinite(self.position) and self.position >= 0):
            raise InputError(f"ensemble: perturbation position must be >= 0 and finite [m], got {self.position!r}")
        if not isinstance(self.launch, dict):
            raise InputError(f"ensemble: perturbation launch must be a dict name -> distribution, "
                             f"got {type(self.launch).__name__}")
        for name, distribution in self.launch.items():
            if not (hasattr(distribution, "rvs") or callable(distribution)):
                raise InputError(f"ensemble: the distribution of launch.{name} must be a scipy.stats frozen "
                                 f"distribution or a function rng -> value, got {type(distribution).__name__}")


def _check(case: Case, perturb: Perturbation) -> None:
    """Launch perturbations name fields of the case's launch."""
    if not perturb.launch:
        return
    if case.launch is None:
        raise InputError("ensemble: launch perturbations need a case with a launch (pynet.one_step/two_step); "
                         "a case read from a namelist has its launch in the mesh already")
    known = [f.name for f in dataclasses.fields(case.launch)]
    unknown = [name for name in perturb.launch if name not in known]
    if unknown:
        raise InputError(f"ensemble: the launch ({type(case.launch).__name__}) has no field {unknown[0]!r}; "
                         f"its fields are: {', '.join(known)}")


def _check_seed(seed) -> None:
    if isinstance(seed, bool) or not (isinstance(seed, (int, np.integer)) and seed >= 0):
        raise InputError(f"ensemble: seed must be an integer >= 0, got {seed!r}")


def _check_quantiles(quantiles) -> None:
    values = np.atleast_1d(np.asarray(quantiles, dtype=object))
    if values.size == 0 or not all(isinstance(q, (int, float, np.integer, np.floating)) and not isinstance(q, bool)
                                   and 0.0 <= float(q) <= 1.0 for q in values):
        raise InputError(f"ensemble: quantiles must be numbers in [0, 1], got {quantiles!r}")


def member_case(case: Case, perturb: Perturbation, seed: int, member: int) -> Case:
    """Member ``member`` of the ensemble of ``case`` with seed ``seed`` (module docstring)."""
    _check_seed(seed)
    _check(case, perturb)
    rng = np.random.default_rng([int(seed), int(member)])
    drawn = {name: _draw(perturb.launch[name], rng) for name in sorted(perturb.launch)}
    if drawn:
        case = case.replace(launch=dataclasses.replace(case.launch, **drawn))
    # the perturbation moves the launched state: the member runs it as its
    # mesh, with the launch's triggers (every other field as the case has it)
    mesh, triggers = case.initial_state()
    displacement = rng.normal(0.0, 1.0, size=mesh.position.shape) * perturb.position
    movable = np.isin(mesh.hold_group, (HOLD_FREE, HOLD_STOWED))
    displacement[~movable] = 0.0
    attributes = {**mesh.attributes, "ensemble_seed": int(seed), "ensemble_member": int(member),
                  "ensemble_position_sd_m": float(perturb.position),
                  **{f"ensemble_launch_{name}": value for name, value in drawn.items()}}
    mesh = dataclasses.replace(mesh, position=mesh.position + displacement, attributes=attributes)
    return dataclasses.replace(case, mesh=mesh, launch=None, triggers=triggers)


@dataclass(frozen=True)
class _Members:
    """The sweep's base: member (and solver setting) -> Case; shipped once to every worker."""

    case: Case
    perturb: Perturbation
    seed: int
    solvers: dict | None = None

    def __call__(self, member, solver=None):
        case = self.case
        if solver is not None:
            case = case.replace(solver=self.solvers[solver])
        return member_case(case, self.perturb, self.seed, member)


def statistics(members: xr.Dataset, quantiles=DEFAULT_QUANTILES) -> xr.Dataset:
    """Mean, standard deviation (ddof = 1) and quantiles over ``member`` of
    every numeric variable that has that dimension, as ``<name>_mean``,
    ``<name>_std`` and ``<name>_quantile`` (dimension ``quantile``). Failed
    members (NaN) are left out."""
    out = {}
    for name, value in members.data_vars.items():
        if "member" not in value.dims or not np.issubdtype(value.dtype, np.floating) or name in _BOOKKEEPING:
            continue
        attrs = value.attrs
        out[f"{name}_mean"] = value.mean("member", skipna=True).assign_attrs(
            {**attrs, "long_name": f"mean over members of: {attrs.get('long_name', name)}"})
        out[f"{name}_std"] = value.std("member", ddof=1, skipna=True).assign_attrs(
            {**attrs, "long_name": f"standard deviation over members (ddof 1) of: {attrs.get('long_name', name)}"})
        out[f"{name}_quantile"] = value.quantile(list(quantiles), dim="member", skipna=True).assign_attrs(
            {**attrs, "long_name": f"quantiles over members of: {attrs.get('long_name', name)}"})
    return xr.Dataset(out)


def ensemble(case: Case, n: int, perturb: Perturbation | None = None, *, seed: int = 0,
             folder: str | os.PathLike, solvers: dict[str, Solver] | None = None,
             quantiles=DEFAULT_QUANTILES, scheduler=None, n_workers: int | None = None, indexes=None,
             progress: bool = False) -> xr.Dataset:
    """Run ``n`` perturbed members of ``case`` on Dask and return their indexes.

    The result has every scalar index of ``ds.pynet.summary()`` over
    ``member`` and every index over (``member``, ``time``), with
    ``statistics`` of them (``<name>_mean``, ``_std``, ``_quantile``). With
    ``solvers`` (name -> Solver) every member runs with each setting, along
    a ``solver`` dimension: the input of :func:`error_against_spread`.
    ``indexes``: a function Dataset -> Dataset to use instead of pynet's
    indexes (e.g. for a case that is not a net). The members' files and
    ``sweep.nc`` are in ``folder``; an interrupted ensemble continues.
    """
    from .sweep import _sweep

    if not isinstance(case, Case) and callable(case):  # `pynet ensemble file.py:function`
        case = case()
    if not isinstance(case, Case):
        raise InputError(f"ensemble: case must be a pynet.Case or a function () -> Case, got {type(case).__name__}")
    if isinstance(n, bool) or not (isinstance(n, (int, np.integer)) and n >= 2):
        raise InputError(f"ensemble: n (members) must be an integer >= 2, got {n!r}")
    _check_seed(seed)
    _check_quantiles(quantiles)
    perturb = Perturbation() if perturb is None else perturb
    _check(case, perturb)
    grid = {"member": list(range(int(n)))}
    if solvers:
        for name, solver in solvers.items():
            if not isinstance(solver, Solver):
                raise InputError(f"ensemble: solvers[{name!r}] must be a pynet.Solver, got {type(solver).__name__}")
        grid["solver"] = list(solvers)
    base = _Members(case, perturb, int(seed), dict(solvers) if solvers else None)
    result = _sweep("ensemble", base, grid, folder=folder, scheduler=scheduler, n_workers=n_workers,
                    time_series=True, indexes=indexes, units={"member": "1"}, progress=progress)
    result.attrs.update(ensemble_members=int(n), ensemble_seed=int(seed),
                        ensemble_position_sd_m=float(perturb.position),
                        ensemble_launch_perturbed=", ".join(sorted(perturb.launch)) or "none")
    return xr.merge([result, statistics(result, quantiles)], combine_attrs="override")


def error_against_spread(result: xr.Dataset, reference: str | None = None, fraction: float = 0.1,
                         floor: float = 0.01) -> xr.Dataset:
    """Numerical error of each index next to its intrinsic spread, over time.

    ``result``: an ensemble run with several ``solvers``. ``reference``: the
    setting taken as exact (default: the one with most right-hand-side
    evaluations). For each index X and setting s:

    - ``<X>_error`` (solver, time): RMS over members of X_s - X_reference,
      the same member (same perturbation) run with the two settings;
    - ``<X>_spread`` (time): standard deviation of X_reference over members;
    - ``<X>_ratio`` (solver): the largest over time of error / max(spread,
      ``floor`` x the spread's largest value): where the spread is tiny
      (before it grows, or where the members happen to agree) the error is
      measured against ``floor`` of the spread's scale instead.

    ``passes`` (solver): every ratio <= ``fraction``; ``cost``: the mean
    right-hand-side evaluations; the attribute ``recommended`` names the
    cheapest setting that passes (the reference if none does).
    """
    if "solver" not in result.dims:
        raise InputError("error_against_spread: the ensemble needs a 'solver' dimension (ensemble(..., solvers=))")
    cost = result.rhs_evaluations_total.mean("member")
    reference = str(cost.idxmax().values) if reference is None else reference
    if reference not in result.solver.values:
        raise InputError(f"error_against_spread: reference {reference!r} is not a setting; "
                         f"settings: {', '.join(map(str, result.solver.values))}")
    if not 0 < fraction:
        raise InputError(f"error_against_spread: fraction must be > 0, got {fraction!r}")
    out = {"cost": cost.assign_attrs(units="1", long_name="mean right-hand-side evaluations per member")}
    ratios = []
    names = [n for n, v in result.data_vars.items() if v.dims == ("member", "solver", "time")]
    for name in names:
        value = result[name]
        exact = value.sel(solver=reference)
        error = np.sqrt(((value - exact) ** 2).mean("member"))
        spread = exact.std("member", ddof=1)
        # near a zero of the spread (early on, or where the members happen to agree) the
        # yardstick is `floor` of the spread's largest value, not the vanishing spread itself
        yardstick = np.maximum(spread, floor * spread.max("time"))
        ratio = (error / yardstick).max("time")
        units = value.attrs.get("units", "")
        out[f"{name}_error"] = error.assign_attrs(units=units, long_name=f"RMS numerical error of {name}")
        out[f"{name}_spread"] = spread.assign_attrs(units=units, long_name=f"intrinsic spread (sd) of {name}")
        out[f"{name}_ratio"] = ratio.assign_attrs(units="1", long_name=f"largest error / spread of {name}")
        ratios.append(ratio)
    worst = xr.concat(ratios, dim="index").max("index")
    out["worst_ratio"] = worst.assign_attrs(units="1", long_name="largest error / spread over the indexes")
    passes = worst <= fraction
    out["passes"] = passes.assign_attrs(long_name=f"every index's error stays below {fraction} x its spread")
    passing = [s for s in result.solver.values if bool(passes.sel(solver=s))]
    recommended = min(passing, key=lambda s: float(cost.sel(solver=s))) if passing else reference
    return xr.Dataset(out, attrs={"reference": reference, "fraction": fraction, "floor": floor,
                                  "recommended": str(recommended)})


def _moments(value: xr.DataArray):
    """Mean, sd (ddof 1) and member count over ``member``, failed members (NaN) left out."""
    return (value.mean("member", skipna=True), value.std("member", ddof=1, skipna=True),
            value.notnull().sum("member"))


def distribution_verdict(reference: xr.Dataset, candidate: xr.Dataset, *, standard_errors: float = 2.0,
                         alpha: float = 0.05, floor: float = 0.01) -> xr.Dataset:
    """Does ``candidate`` (a cheaper setting: a method, a tolerance, a
    coarser equivalent net) give the same distribution of each index as
    ``reference``? Both are :func:`ensemble` results of the same deployment.

    Past saturation two settings on one member differ like two members, so
    member-by-member errors cannot pass any setting (docs/ensembles.md);
    this compares the distributions. For each index X that both have (the
    scalars over ``member`` and the series over ``member`` and ``time``, on
    the times both have), at every time:

    - the means agree: |mean_c - mean_r| <= ``standard_errors`` x
      sqrt(sd_r^2 / n_r + sd_c^2 / n_c), the standard error of the
      difference of the means;
    - the spreads agree: sd_c^2 / sd_r^2 lies inside the two-sided F-test
      bounds at level ``alpha`` (F(alpha/2) and F(1 - alpha/2) with
      n_c - 1 and n_r - 1 degrees of freedom).

    Where the spread is tiny (at the start, before the members part; or
    where they happen to agree) it measures nothing: the standard error is
    taken at least ``floor`` x the largest reference spread over time (x the
    same sqrt(1/n_r + 1/n_c)); the F test compares the spreads raised to
    that floor, and is skipped while both are below it. Requiring every time is stricter than the level of
    each test (the curves are strongly correlated in time, so much less
    than a Bonferroni factor): a setting that passes is safe to use.

    Returns per index ``<X>_mean_gap`` (the largest |mean difference| /
    standard error), ``<X>_spread_ratio_min`` and ``_max`` (of sd_c / sd_r
    over the tested times), ``<X>_passes``; and the attributes ``passes``
    (every index) and the F bounds on sd_c / sd_r.
    """
    from scipy import stats

    for name, result in (("reference", reference), ("candidate", candidate)):
        if not isinstance(result, xr.Dataset) or "member" not in result.dims:
            raise InputError(f"distribution_verdict: {name} must be an ensemble result (a Dataset with a "
                             "'member' dimension: pynet.ensemble)")
    if not (standard_errors > 0 and 0 < alpha < 1 and floor >= 0):
        raise InputError(f"distribution_verdict: standard_errors must be > 0, alpha in (0, 1) and floor >= 0; "
                         f"got {standard_errors!r}, {alpha!r}, {floor!r}")
    if "time" in reference.dims and "time" in candidate.dims:
        reference, candidate = xr.align(reference, candidate, join="inner", exclude=["member"])
    names = [n for n, v in reference.data_vars.items()
             if n in candidate and v.dims in (("member",), ("member", "time")) and candidate[n].dims == v.dims
             and np.issubdtype(v.dtype, np.floating) and n not in _BOOKKEEPING
             and not n.endswith("_total")]
    if not names:
        raise InputError("distribution_verdict: the two ensembles have no index in common")
    out, verdicts, bounds = {}, [], None
    for name in names:
        mean_r, sd_r, n_r = _moments(reference[name])
        mean_c, sd_c, n_c = _moments(candidate[name])
        # members that failed leave fewer degrees of freedom: the bounds use the smallest counts
        dof_r, dof_c = int(n_r.min()) - 1, int(n_c.min()) - 1
        if dof_r < 1 or dof_c < 1:
            raise InputError(f"distribution_verdict: {name} needs at least 2 completed members on each side")
        low, high = (math.sqrt(stats.f.ppf(q, dof_c, dof_r)) for q in (alpha / 2, 1 - alpha / 2))
        bounds = (low, high) if bounds is None else (max(bounds[0], low), min(bounds[1], high))
        scale = float(sd_r.max()) * floor
        standard_error = np.maximum(np.sqrt(sd_r**2 / n_r + sd_c**2 / n_c), scale * np.sqrt(1 / n_r + 1 / n_c))
        gap = abs(mean_c - mean_r) / standard_error
        gap = gap.where(np.isfinite(gap), 0.0 if scale == 0 else np.inf)  # both spreads and the floor 0: equal or not
        # a spread below the floor measures nothing: it is raised to the floor on both sides, so a
        # time where one ensemble happens to agree to the bit (a tension of 0 before the first snap)
        # does not make an infinite ratio
        tested = np.maximum(sd_r, sd_c) > scale
        ratio = (np.maximum(sd_c, scale) / np.maximum(sd_r, scale)).where(tested)
        ratio_min = float(ratio.min(skipna=True)) if bool(tested.any()) else 1.0
        ratio_max = float(ratio.max(skipna=True)) if bool(tested.any()) else 1.0
        worst_gap = float(gap.max())
        passes = worst_gap <= standard_errors and low <= ratio_min and ratio_max <= high
        units = reference[name].attrs.get("units", "")
        out[f"{name}_mean_gap"] = xr.DataArray(worst_gap, attrs={
            "units": "1", "long_name": f"largest |mean difference| / its standard error of {name} ({units})"})
        out[f"{name}_spread_ratio_min"] = xr.DataArray(ratio_min, attrs={
            "units": "1", "long_name": f"smallest candidate / reference sd of {name} where tested"})
        out[f"{name}_spread_ratio_max"] = xr.DataArray(ratio_max, attrs={
            "units": "1", "long_name": f"largest candidate / reference sd of {name} where tested"})
        out[f"{name}_passes"] = xr.DataArray(passes, attrs={
            "long_name": f"mean within {standard_errors:g} standard errors and spread inside the F bounds, "
                         f"at every time, of {name}"})
        verdicts.append(passes)
    return xr.Dataset(out, attrs={"passes": int(all(verdicts)), "indexes_passing": int(sum(verdicts)),
                                  "indexes_tested": len(verdicts), "standard_errors": standard_errors,
                                  "alpha": alpha, "floor": floor, "spread_ratio_bounds": list(bounds)})


def recommend(reference: xr.Dataset, candidates: dict, *, indexes=None, **verdict_options) -> dict:
    """The cheapest of ``candidates`` (name -> ensemble result) whose
    distributions pass :func:`distribution_verdict` against ``reference``,
    for the ``indexes`` given (default: every index both have), and for each
    index separately. Cost: the mean process CPU time of a member
    (``cpu_time_s``), else its right-hand-side evaluations.

    Returns {"overall": name or None, "per_index": {index: name or None},
    "cost": {name: cost}, "verdicts": {name: Dataset}}."""
    if not isinstance(candidates, dict) or not candidates:
        raise InputError("recommend: candidates must be a non-empty dict name -> ensemble result")

    def cost(result):
        for name in ("cpu_time_s", "rhs_evaluations_total"):
            if name in result:
                return float(result[name].mean("member", skipna=True))
        return math.inf

    costs = {name: cost(result) for name, result in candidates.items()}
    verdicts = {name: distribution_verdict(reference, result, **verdict_options)
                for name, result in candidates.items()}
    every = sorted({k[:-len("_passes")] for v in verdicts.values() for k in v.data_vars if k.endswith("_passes")})
    chosen = list(indexes) if indexes is not None else every

    def passing(index):
        return [n for n, v in verdicts.items() if f"{index}_passes" in v and bool(v[f"{index}_passes"])]

    per_index = {}
    for index in every:
        names = passing(index)
        per_index[index] = min(names, key=costs.get) if names else None
    overall = [n for n in candidates if all(n in passing(index) for index in chosen)]
    return {"overall": min(overall, key=costs.get) if overall else None, "per_index": per_index,
            "cost": costs, "verdicts": verdicts}
