"""The case schema: every namelist group and key, with its type, default,
range, units and meaning, written once.

From this table come, at build time, the Fortran reader's declarations,
namelist statements, defaults, key lists, range checks and effective-namelist
writer (``fortran/io/generate_case_keys.py`` writes ``pynet_case_keys.f90``),
and at run time the Python option classes (pynet.Scene, Solver, Output,
Contact) and the key tables of docs/namelist.md (tests/test_schema.py checks
that the doc is the table's). The Fortran reader stays the only reader of
case files.

This module imports nothing from pynet: the build's generator loads it by
path, before the package exists.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Key", "Group", "GROUPS", "MAX_TRIGGERS", "group", "key", "markdown_table"]

#: most triggers a namelist holds: the length of every per-trigger key of &launch
MAX_TRIGGERS = 16


@dataclass(frozen=True)
class Key:
    """One namelist key."""

    name: str
    #: 'real', 'integer', 'logical' or 'string'
    type: str
    #: the value in effect when the key is not given; a vector's whole value;
    #: for a per-trigger key, the value of one trigger; None = required
    default: object
    #: SI units, '-' for none
    units: str = "-"
    #: the allowed values as the messages and the doc state them: '> 0', '>= 0',
    #: '> 1', '(0, 1)', '[0, 1e4)', ... ('' = any finite value)
    range: str = ""
    #: the reader checks `range` itself (False: the code that uses the key
    #: checks it, because the bound depends on other keys or on the mesh)
    checked: bool = True
    #: a string key's allowed values
    choices: tuple[str, ...] = ()
    #: vector length (0 = scalar)
    length: int = 0
    #: one value (or vector of `length`) per trigger, MAX_TRIGGERS of them
    per_trigger: bool = False
    #: what the key means (the doc's text)
    meaning: str = ""

    @property
    def shape_text(self) -> str:
        if self.per_trigger:
            return "(:, k)" if self.length else "(k)"
        return ""


@dataclass(frozen=True)
class Group:
    name: str
    keys: tuple[Key, ...]
    #: the doc's sentence above the table
    summary: str = ""


def _vector(values):
    return tuple(float(v) for v in values)


GROUPS: tuple[Group, ...] = (
    Group("scene", (
        Key("kind", "string", "vacuum", choices=("vacuum", "ground", "orbit"),
            meaning="`'vacuum'` (no gravity, no air), `'ground'` (uniform gravity + air), `'orbit'` (central "
                    "gravity relative to a circular reference orbit, no air)"),
        Key("gravity", "real", _vector((0.0, 0.0, -9.80665)), "m/s^2", length=3,
            meaning="uniform gravity vector (`ground` only)"),
        Key("air_density", "real", 1.225, "kg/m^3", "[0, 1e4)",
            meaning="air density (`ground` only); `0` switches air off"),
        Key("wind", "real", _vector((0.0, 0.0, 0.0)), "m/s", length=3, meaning="wind velocity (`ground` only)"),
        Key("mu", "real", 3.986004418e14, "m^3/s^2", "> 0", meaning="gravitational parameter G M (`orbit` only)"),
        Key("orbit_radius", "real", 6878137.0, "m", "> 0",
            meaning="radius of the circular reference orbit (`orbit` only; 500 km above the WGS-84 equator)"),
    )),
    Group("mesh", (
        Key("file", "string", None, meaning="mesh NetCDF file, relative to the namelist's folder unless absolute"),
    )),
    Group("tether", (
        Key("density", "real", 1440.0, "kg/m^3", "> 0", meaning="material density (Kevlar 49)"),
        Key("modulus", "real", 200.0e9, "Pa", "> 0",
            meaning="Young's modulus E in the damping term `2 zeta sqrt(lambda E A)`"),
        Key("damping_ratio", "real", 0.1, "-", ">= 0",
            meaning="zeta, relative to the element's own mass (our assumption: the paper's ball-falling test S2 "
                    "is not available)"),
        Key("stress_coefficients", "real", _vector((0.0, 0.0, 0.0, 0.0)), "Pa", length=4,
            meaning="c1..c4 of sigma(e) = c1 e + c2 e² + c3 e³ + c4 e⁴; all zero means linear with c1 = "
                    "`modulus` (an element's own `element_modulus` where the mesh file gives one)"),
    ), "Material of every element whose mesh file does not set it per element."),
    Group("launch", (
        Key("trigger_node", "integer", -1, "-", ">= 0 or -1", checked=False, per_trigger=True,
            meaning="watched node (0-based); `-1` = unset; any other negative value is an error"),
        Key("trigger_axis", "real", _vector((0.0, 0.0, 1.0)), "-", "non-zero", checked=False, length=3,
            per_trigger=True, meaning="direction (normalised on use)"),
        Key("trigger_distance", "real", 0.0, "m", "> 0", checked=False, per_trigger=True,
            meaning="distance that fires the trigger"),
    ), f"Up to {MAX_TRIGGERS} triggers, numbered 1, 2, ... without gaps."),
    Group("solver", (
        Key("method", "string", "dopri5", choices=("dopri5", "dop853", "rosenbrock", "verlet"),
            meaning="the integrator (see below)"),
        Key("rtol", "real", 1.0e-6, "-", "(0, 1)", meaning="relative tolerance"),
        Key("atol", "real", 1.0e-6, "m, m/s", "> 0", meaning="absolute tolerance on positions and velocities"),
        Key("safety", "real", 0.9, "-", "(0, 1)", meaning="safety factor"),
        Key("fac_min", "real", 0.2, "-", "(0, 1)", meaning="smallest step-change factor"),
        Key("fac_max", "real", 10.0, "-", "> 1", meaning="largest step-change factor"),
        Key("beta", "real", 0.04, "-", "[0, 0.5/k]", checked=False,
            meaning="PI exponent on the previous error (0 = I control); k is the error exponent's denominator: "
                    "[0, 0.1] for `'dopri5'`, [0, 0.0625] for `'dop853'`, [0, 0.25] for `'rosenbrock'` "
                    "([0, 0.2], unused, for `'verlet'`). The rule is a linear recurrence in log h whose roots "
                    "leave the unit circle at k beta = 4/7; past it a small error shrinks the step (DOPRI5 at "
                    "beta 0.2 fell to 5e-17 s)"),
        Key("h_init", "real", 0.0, "s", ">= 0", meaning="first step; 0 = Hairer's automatic estimate"),
        Key("h_max", "real", 0.0, "s", ">= 0", meaning="largest step; 0 = no limit"),
        Key("max_steps", "integer", 10_000_000, "-", ">= 1",
            meaning="most steps (accepted + rejected); the run fails with a diagnosis past it"),
        Key("energy_atol", "real", 0.0, "J", ">= 0",
            meaning="absolute tolerance of the energy quadratures; 0 = `rtol` × (initial kinetic + elastic "
                    "energy), at least `rtol` × 1 J"),
        Key("air_interval", "integer", 1, "-", ">= 1",
            meaning="with `'verlet'`: the air forces (cross-flow on elements, bluff drag on nodes) are evaluated "
                    "every `air_interval` steps and held in between (multirate: air changes on a slower clock "
                    "than the tethers); 1 = every step. Only `'verlet'` may hold them (an adaptive method's "
                    "right-hand side must be a function of the state); docs/performance.md gives the error "
                    "this adds against an ensemble's spread"),
    )),
    Group("output", (
        Key("file", "string", "pynet.nc",
            meaning="NetCDF trajectory file, relative to the working folder (`-o` overrides); not empty"),
        Key("t_end", "real", 1.0, "s", "> 0", meaning="end time"),
        Key("interval", "real", 0.01, "s", "(0, t_end]", checked=False,
            meaning="time between records; the last record is at t_end; at most 1e7 records"),
        Key("write_velocity", "logical", True, meaning="write node velocities"),
        Key("write_tension", "logical", True, meaning="write element tensions"),
        Key("overwrite", "logical", False, meaning="replace an existing file (`--overwrite` does the same)"),
        Key("crossings", "logical", False,
            meaning="in a run without contact, count the chords passing through each other after each step "
                    "(with contact they are always looked for: a step through which chords passed is taken back); "
                    "off by default: in a deployment from the canister it costs 1.75x the demo's CPU and "
                    "several times a 56 m run's (docs/contact.md)"),
    )),
    Group("contact", (
        Key("enabled", "logical", False, meaning="tether elements touch and push each other apart"),
        Key("thickness", "real", 0.0, "m", ">= 0",
            meaning="distance of two chords at first touch; 0 = the tethers' diameter (the largest "
                    "`element_diameter` of the mesh: the law has one thickness)"),
        Key("stiffness", "real", 1.0e6, "N/m", "> 0",
            meaning="normal stiffness k of the contact spring; inside half the thickness the barrier "
                    "k d_b^2 (1 - x)^3 / x (x = d/d_b, d_b = thickness/2) is added, so that no load brings "
                    "the chords' axes together"),
        Key("damping", "real", 0.0, "N s/m", ">= 0",
            meaning="normal damping c of the contact dashpot (for a damping ratio zeta of a pair of reduced "
                    "mass m: c = 2 zeta sqrt(k m))"),
        Key("friction", "real", 0.0, "-", ">= 0", meaning="Coulomb friction coefficient; 0 = none"),
        Key("slip_speed", "real", 1.0e-3, "m/s", "> 0",
            meaning="sliding speed below which friction is viscous instead of Coulomb"),
        Key("skin", "real", 1.0e-2, "m", "> 0",
            meaning="Verlet skin of the pair list: pairs closer than thickness + skin are watched; the list is "
                    "rebuilt when a node has moved half of it. 10 mm: detection and forces under the RHS's cost on "
                    "the open and the deploying 10^4-node net (2 mm: 1.6x and 2.7x; 50 mm lists 152k pairs "
                    "mid-deployment; bench/README.md, contact section)"),
        Key("tangle_time", "real", 0.1, "s", "> 0",
            meaning="a pair of elements in contact without a break for at least this long counts as a lasting "
                    "tangle (the `lasting_contacts` index); a bounce or a tether brushing past lasts far less"),
    ), "Self-contact between tether elements (off unless `enabled`)."),
)


def group(name: str) -> Group:
    """The group called ``name``."""
    for candidate in GROUPS:
        if candidate.name == name:
            return candidate
    raise KeyError(name)


def key(group_name: str, key_name: str) -> Key:
    """The key ``key_name`` of group ``group_name``."""
    for candidate in group(group_name).keys:
        if candidate.name == key_name:
            return candidate
    raise KeyError(f"{group_name}.{key_name}")


def value_text(value, kind: str) -> str:
    """A value as the doc writes it (namelist spelling)."""
    if value is None:
        return "(required)"
    if isinstance(value, tuple):
        return ", ".join(value_text(v, kind) for v in value)
    if kind == "logical":
        return ".true." if value else ".false."
    if kind == "string":
        return f"'{value}'"
    if kind == "integer":
        return str(int(value))
    return _real_text(float(value))


def _real_text(value: float) -> str:
    """The shortest exact spelling: 200e9 as 2e11, not 200000000000.0."""
    text = repr(value)
    if "e" in text or len(text) <= 10:
        return text
    for digits in range(17):
        short = f"{value:.{digits}e}"
        if float(short) == value:
            mantissa, exponent = short.split("e")
            return f"{mantissa}e{int(exponent)}"
    return text


def markdown_table(group_name: str) -> str:
    """The doc's table of a group: one row per key."""
    rows = ["| key | type | units | default | range | meaning |", "|---|---|---|---|---|---|"]
    for item in group(group_name).keys:
        kind = item.type + (f"({item.length})" if item.length else "")
        if item.choices:
            allowed = "one of " + ", ".join(f"`'{c}'`" for c in item.choices)
        else:
            allowed = f"`{item.range}`" if item.range else "finite" if item.type == "real" else "–"
        units = "–" if item.units == "-" else item.units
        default = "(required)" if item.default is None else f"`{value_text(item.default, item.type)}`"
        rows.append(f"| `{item.name}{item.shape_text}` | {kind} | {units} | {default} | {allowed} | {item.meaning} |")
    return "\n".join(rows) + "\n"
