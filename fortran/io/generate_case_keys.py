#!/usr/bin/env python3
"""Write the Fortran module pynet_case_keys from the case schema (pynet/schema.py).

    generate_case_keys.py SCHEMA OUTPUT
    generate_case_keys.py SCHEMA OUTPUT --defaults

With --defaults it writes the core's module pynet_case_defaults instead: the
default of every number and logical of the groups the core's own types
carry (&scene, &solver) as named constants, so that those types take their
defaults from the table too.

The module holds, per namelist group, a derived type with every key at its
default, the namelist statement and its read, the checks of the keys' own
ranges, and the effective-namelist text; and the lists of groups and keys.
pynet_case.f90 turns the checked keys into a case. Run by meson at build time
with the build's Python; the schema is loaded by path (the package is not
built yet).
"""

from __future__ import annotations

import importlib.util
import re
import sys


def load_schema(path):
    spec = importlib.util.spec_from_file_location("case_schema", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules["case_schema"] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def real_literal(value) -> str:
    # repr is the shortest text that reads back to the same double, and a
    # Fortran compiler rounds a decimal literal correctly: the same number
    text = repr(float(value))
    if "e" in text or "E" in text:
        mantissa, exponent = text.lower().split("e")
        if "." not in mantissa:
            mantissa += ".0"
        text = f"{mantissa}e{exponent}"
    return text + "_dp"


def fortran_quote(text: str) -> str:
    return '"' + text.replace('"', '""') + '"'


def literal(key, value) -> str:
    if key.type == "real":
        if isinstance(value, tuple):
            return "[" + ", ".join(real_literal(v) for v in value) + "]"
        return real_literal(value)
    if key.type == "integer":
        return str(int(value))
    if key.type == "logical":
        return ".true." if value else ".false."
    return fortran_quote("" if value is None else value)


def declaration(key, schema) -> str:
    """The variable's type and shape, as in the type and in the namelist routine."""
    base = {"real": "real(dp)", "integer": "integer", "logical": "logical",
            "string": "character(len=path_length)"}[key.type]
    dims = []
    if key.length:
        dims.append(str(key.length))
    if key.per_trigger:
        dims.append("max_triggers")
    return base, f"({', '.join(dims)})" if dims else ""


def initial(key) -> str:
    """The type's default: vectors start unset, so that one given with too few
    values is caught (the namelist read fills only what is written)."""
    if key.length:
        return "unset"
    return literal(key, key.default)


def condition(expression: str, key) -> tuple[str, str]:
    """Fortran test that holds inside the key's range, and the range's words."""
    text = key.range
    finite = key.type == "real"
    one_sided = re.fullmatch(r"(>=|>)\s*(\S+)", text)
    if one_sided:
        operator, bound = one_sided.groups()
        bound = real_literal(float(bound)) if key.type == "real" else str(int(float(bound)))
        test = f"{expression} {operator} {bound}"
        if finite:
            return f"{test} .and. ieee_is_finite({expression})", f"{text} and finite"
        return test, text
    interval = re.fullmatch(r"([\[(])\s*([^,]+),\s*([^\])]+)([\])])", text)
    if interval:
        left, low, high, right = interval.groups()
        low_test = f"{expression} {'>=' if left == '[' else '>'} {real_literal(float(low))}"
        high_test = f"{expression} {'<=' if right == ']' else '<'} {real_literal(float(high))}"
        return f"{low_test} .and. {high_test}", f"in {text}"
    raise ValueError(f"range {text!r} of {key.name}: not one the generator knows")


def choice_words(choices) -> str:
    quoted = [f"'{c}'" for c in choices]
    return ", ".join(quoted[:-1]) + " or " + quoted[-1] if len(quoted) > 1 else quoted[0]


def units_suffix(key) -> str:
    return "" if key.units == "-" else f" [{key.units}]"


def generate(schema) -> str:
    groups = schema.GROUPS
    lines = []
    out = lines.append
    out("!> The case schema's keys, generated from pynet/schema.py by")
    out("!> fortran/io/generate_case_keys.py: do not edit; edit the schema.")
    out("!>")
    out("!> Per namelist group: a type holding every key at its default, the")
    out("!> namelist read, the checks of each key's own range, and the")
    out("!> effective-namelist text. pynet_case turns the checked keys into a case.")
    out("module pynet_case_keys")
    out("   use pynet_kinds, only : dp")
    out("   use pynet_error, only : error_type, fatal_error")
    out("   use pynet_text, only : real_text, int_text")
    out("   use pynet_namelist_text, only : group_start, group_end, key_real, key_reals, key_int, key_ints, &")
    out("      & key_logical, key_string")
    out("   use, intrinsic :: ieee_arithmetic, only : ieee_is_finite")
    out("   implicit none")
    out("   private")
    types = ", ".join(f"{g.name}_keys" for g in groups)
    out(f"   public :: case_keys, {types}")
    out("   public :: max_triggers, path_length, group_names, group_list, known_keys, read_group, check_keys, &")
    out("      & keys_text")
    out("")
    out("   !> most triggers a namelist can define")
    out(f"   integer, parameter :: max_triggers = {schema.MAX_TRIGGERS}")
    out("   !> length of a string value's buffer: a value is checked whole (a short")
    out("   !> buffer once cut 'orbit           junk' to 'orbit')")
    out("   integer, parameter :: path_length = 4096")
    out("   !> a vector element the namelist did not set (no one writes -huge as a value)")
    out("   real(dp), parameter :: unset = -huge(1.0_dp)")
    width = max(len(g.name) for g in groups)
    out("   !> the groups, in the order they are read and written")
    out(f"   character(len={width}), parameter :: group_names({len(groups)}) = [character(len={width}) :: "
        + ", ".join(fortran_quote(g.name) for g in groups) + "]")
    out("   !> the groups, for messages")
    out("   character(len=*), parameter :: group_list = " + fortran_quote(", ".join(f"&{g.name}" for g in groups)))
    out("")
    for g in groups:
        out(f"   !> the keys of &{g.name}")
        out(f"   type :: {g.name}_keys")
        for key in g.keys:
            base, dims = declaration(key, schema)
            out(f"      !> {key.meaning.splitlines()[0][:100]}" + units_suffix(key))
            out(f"      {base} :: {key.name}{dims} = {initial(key)}")
        out(f"   end type {g.name}_keys")
        out("")
    out("   !> every group's keys")
    out("   type :: case_keys")
    for g in groups:
        out(f"      type({g.name}_keys) :: {g.name}")
    out("   end type case_keys")
    out("")
    out("contains")
    out("")
    # ---------------------------------------------------------------- keys
    out("   !> the keys a group accepts, space-separated; '' for an unknown group")
    out("   pure function known_keys(group) result(keys)")
    out("      character(len=*), intent(in) :: group")
    out("      character(len=:), allocatable :: keys")
    out("")
    out("      select case (group)")
    for g in groups:
        out(f"      case ({fortran_quote(g.name)})")
        out(f"         keys = {fortran_quote(' '.join(k.name for k in g.keys))}")
    out("      case default")
    out('         keys = ""')
    out("      end select")
    out("   end function known_keys")
    out("")
    # ---------------------------------------------------------------- read
    out("   !> read a group from `unit` (a whole file, from where it stands) or from")
    out("   !> `text` (one `&group key = value /`); keys not given keep their values")
    out("   subroutine read_group(keys, group, stat, message, unit, text)")
    out("      type(case_keys), intent(inout) :: keys")
    out("      character(len=*), intent(in) :: group")
    out("      integer, intent(out) :: stat")
    out("      character(len=*), intent(inout) :: message")
    out("      integer, intent(in), optional :: unit")
    out("      character(len=*), intent(in), optional :: text")
    out("")
    out("      select case (group)")
    for g in groups:
        out(f"      case ({fortran_quote(g.name)})")
        out(f"         call read_{g.name}(keys%{g.name}, stat, message, unit, text)")
    out("      case default")
    out("         stat = -1")
    out('         message = "unknown group &"//group')
    out("      end select")
    out("   end subroutine read_group")
    out("")
    for g in groups:
        names = [k.name for k in g.keys]
        out(f"   subroutine read_{g.name}(keys, stat, message, unit, text)")
        out(f"      type({g.name}_keys), intent(inout) :: keys")
        out("      integer, intent(out) :: stat")
        out("      character(len=*), intent(inout) :: message")
        out("      integer, intent(in), optional :: unit")
        out("      character(len=*), intent(in), optional :: text")
        for key in g.keys:
            base, dims = declaration(key, schema)
            out(f"      {base} :: {key.name}{dims}")
        out(f"      namelist /{g.name}/ " + ", ".join(names))
        out("")
        for name in names:
            out(f"      {name} = keys%{name}")
        out("      if (present(unit)) then")
        out(f"         read(unit, nml={g.name}, iostat=stat, iomsg=message)")
        out("      else")
        out(f"         read(text, nml={g.name}, iostat=stat, iomsg=message)")
        out("      end if")
        for name in names:
            out(f"      keys%{name} = {name}")
        out(f"   end subroutine read_{g.name}")
        out("")
    # ---------------------------------------------------------------- check
    out("   !> each key within its own range: vectors given whole, strings not cut,")
    out("   !> choices among theirs, numbers in range (ranges that depend on other")
    out("   !> keys or on the mesh are checked where the keys are used)")
    out("   subroutine check_keys(keys, error)")
    out("      type(case_keys), intent(inout) :: keys")
    out("      type(error_type), allocatable, intent(out) :: error")
    out("")
    for g in groups:
        out(f"      call check_{g.name}(keys%{g.name}, error); if (allocated(error)) return")
    out("   end subroutine check_keys")
    out("")
    for g in groups:
        out(f"   subroutine check_{g.name}(keys, error)")
        out(f"      type({g.name}_keys), intent(inout) :: keys")
        out("      type(error_type), allocatable, intent(out) :: error")
        if any(k.per_trigger and k.length for k in g.keys):
            out("      integer :: k")
        out("")
        where = g.name
        for key in g.keys:
            x = f"keys%{key.name}"
            if key.type == "string":
                out(f"      if ({x}(len({x}):len({x})) /= \" \") then")
                out(f"         call fatal_error(error, \"{where}: {key.name} is longer than \"//int_text(len({x}))// &")
                out("            & \" characters\"); return")
                out("      end if")
                out(f"      {x} = adjustl({x})")
                if key.choices:
                    tests = " .or. ".join(f"{x} == {fortran_quote(c)}" for c in key.choices)
                    out(f"      if (.not. ({tests})) then")
                    out(f"         call fatal_error(error, \"{where}: {key.name} must be {choice_words(key.choices)}, "
                        f"got '\"//trim({x})//\"'\"); return")
                    out("      end if")
            elif key.length:
                default = literal(key, key.default)
                if key.per_trigger:
                    out("      do k = 1, max_triggers")
                    out(f"         call whole_vector(\"{where}\", \"{key.name}\", {x}(:, k), {default}, error, k)")
                    out("         if (allocated(error)) return")
                    out("      end do")
                else:
                    out(f"      call whole_vector(\"{where}\", \"{key.name}\", {x}, {default}, error)")
                    out("      if (allocated(error)) return")
                if key.checked:
                    out(f"      if (.not. all(ieee_is_finite({x}))) then")
                    out(f"         call fatal_error(error, \"{where}: {key.name} must be finite\"); return")
                    out("      end if")
            elif key.checked and key.type in ("real", "integer") and key.range:
                test, words = condition(x, key)
                text = "real_text" if key.type == "real" else "int_text"
                out(f"      if (.not. ({test})) then")
                out(f"         call fatal_error(error, \"{where}: {key.name} must be {words}{units_suffix(key)}, got \"// &")
                out(f"            & {text}({x})); return")
                out("      end if")
        out(f"   end subroutine check_{g.name}")
        out("")
    out("   !> a vector key given whole (the namelist read fills only what is")
    out("   !> written), or not at all (its default); `trigger`: the column's trigger")
    out("   subroutine whole_vector(group, key, values, default, error, trigger)")
    out("      character(len=*), intent(in) :: group, key")
    out("      real(dp), intent(inout) :: values(:)")
    out("      real(dp), intent(in) :: default(:)")
    out("      type(error_type), allocatable, intent(inout) :: error")
    out("      integer, intent(in), optional :: trigger")
    out("      integer :: given")
    out("      character(len=:), allocatable :: which")
    out("")
    out("      given = count(values /= unset)")
    out("      if (given == 0) then")
    out("         values = default")
    out("      else if (given < size(values)) then")
    out('         which = ""')
    out('         if (present(trigger)) which = " of trigger "//int_text(trigger)')
    out('         call fatal_error(error, group//": "//key//which//" needs "//int_text(size(values))//" values, got "// &')
    out("            & int_text(given))")
    out("      end if")
    out("   end subroutine whole_vector")
    out("")
    # ---------------------------------------------------------------- text
    out("   !> the namelist with every key in effect; per-trigger keys for the")
    out("   !> first `n_trigger` triggers only")
    out("   function keys_text(keys, n_trigger) result(text)")
    out("      type(case_keys), intent(in) :: keys")
    out("      integer, intent(in) :: n_trigger")
    out("      character(len=:), allocatable :: text")
    out("")
    out('      text = ""')
    for g in groups:
        out(f"      associate (g => keys%{g.name})")
        out(f"         text = text//group_start({fortran_quote(g.name)})")
        triggered = [k for k in g.keys if k.per_trigger]
        if triggered:
            out("         if (n_trigger > 0) then")
        for key in g.keys:
            x = f"g%{key.name}"
            indent = "            " if key.per_trigger else "         "
            if key.per_trigger:
                x = f"g%{key.name}(:, 1:n_trigger)" if key.length else f"g%{key.name}(1:n_trigger)"
                if key.length:
                    x = f"reshape({x}, [{key.length}*n_trigger])"
            writer = {"real": "key_reals" if (key.length or key.per_trigger) else "key_real",
                      "integer": "key_ints" if key.per_trigger else "key_int",
                      "logical": "key_logical", "string": "key_string"}[key.type]
            if key.type == "string":
                x = f"trim({x})"
            out(f"{indent}text = text//{writer}({fortran_quote(key.name)}, {x})")
        if triggered:
            out("         end if")
        out("         text = text//group_end()")
        out("      end associate")
    out("   end function keys_text")
    out("end module pynet_case_keys")
    return "\n".join(piece for line in lines for piece in wrap(line)) + "\n"


def wrap(line: str, width: int = 110) -> list[str]:
    """A long statement as continuation lines. Each break is at a blank and the
    next line starts with `&`, so that a break inside a string keeps it exact."""
    if len(line) <= width or line.lstrip().startswith("!"):
        return [line]
    indent = line[: len(line) - len(line.lstrip())]
    pieces = []
    rest = line
    while len(rest) > width:
        cut = rest.rfind(" ", len(indent) + 10, width - 2)
        if cut < 0:
            break
        pieces.append(rest[:cut] + "&")
        rest = indent + "   &" + rest[cut:]
    pieces.append(rest)
    return pieces


#: groups whose keys the core's own types hold (scene_type, controller_type)
CORE_GROUPS = ("scene", "solver")


def generate_defaults(schema) -> str:
    """pynet_case_defaults: <group>_<key>_default for every number and logical
    of CORE_GROUPS (the core has no I/O and no other view of the table)."""
    lines = ["!> The defaults of the case schema's &scene and &solver keys, generated from",
             "!> pynet/schema.py by fortran/io/generate_case_keys.py --defaults: do not",
             "!> edit; edit the schema. The core's scene_type and controller_type take",
             "!> their defaults from here.",
             "module pynet_case_defaults",
             "   use pynet_kinds, only : dp",
             "   implicit none",
             "   public"]
    for group_name in CORE_GROUPS:
        for key in schema.group(group_name).keys:
            if key.type == "string":
                continue
            name = f"{group_name}_{key.name}_default"
            kind = {"real": "real(dp)", "integer": "integer", "logical": "logical"}[key.type]
            shape = f"({len(key.default)})" if isinstance(key.default, tuple) else ""
            unit = f" [{key.units}]" if key.units and key.units != "-" else ""
            lines.append(f"   !> &{group_name} {key.name}{unit}")
            lines.extend(wrap(f"   {kind}, parameter :: {name}{shape} = {literal(key, key.default)}"))
    lines.append("end module pynet_case_defaults")
    return "\n".join(lines) + "\n"


def main(argv):
    schema_path, output_path = argv[1:3]
    schema = load_schema(schema_path)
    text = generate_defaults(schema) if "--defaults" in argv[3:] else generate(schema)
    with open(output_path, "w", encoding="utf-8") as handle:
        handle.write(text)


if __name__ == "__main__":
    main(sys.argv)
